"""Version of the simulator's code, for cache keys and for checking old sites."""

import ast
import functools
import hashlib
from pathlib import Path


def _code_only(source: str) -> str:
    """Dump of a module's syntax tree without docstrings (comments are not in it either)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, 'body', None)
        if (isinstance(body, list) and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            body[0] = ast.Pass()
    return ast.dump(tree)


_NOT_GENERATING = ('cli.py', 'bench.py', 'version.py')


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """
    Return a hash of the simulator's code (and the camera and geometry modules).

    Docstrings, comments and formatting do not count, so editing documentation
    does not invalidate cached sites; nor do the modules that generate nothing (the
    command line, the benchmark, this one).
    """
    here = Path(__file__).resolve().parent
    sources = ([p for p in sorted(here.glob('*.py')) if p.name not in _NOT_GENERATING]
               + [here.parent / 'cameras.py', here.parent / 'geometry.py'])
    digest = hashlib.sha256()
    for path in sources:
        digest.update(path.name.encode())
        digest.update(_code_only(path.read_text(encoding='utf-8')).encode())
    return digest.hexdigest()[:12]
