"""
Synthetic building with exact ground truth: floor plan, textured 3D world, 360 and phone views.

``unav sim --seed S --out DIR [--size small|medium] [--config default|hard]
[--OPTION VALUE ...]`` (or :func:`generate_site` with ``options``) writes,
deterministically from the seed and the options::

    DIR/
      site.json            ground truth and metadata (fields below)
      floorplan.png        architect-style plan: walls dark (25) on light paper (250),
                           0.15 m thick, door gaps with thin grey swings, grey room labels
                           (plan_style 'clean'; 'architect': see floorplan.draw_floorplan)
      overview.png         plan + mapping trajectory + test points + walk, for people
      mapping/             frame_0000.jpg ...  equirectangular panoramas (2048x1024)
        trajectory.tum     one row per frame, same order: `timestamp tx ty tz qx qy qz qw`
        poses.csv          `name,x_px,y_px,yaw_deg,height_m`, same order
        mapping.mp4        only with --mp4 (2 fps)
      queries/             q{point:02d}_{k}.jpg  perspective photos at unseen test points
        queries.csv        `image,x_px,y_px,heading_deg,fov_deg,point,width,height,focal_px,
                            height_m,pitch_deg,x_m,y_m,gain,noise_sigma,blur_sigma,
                            roll_deg[,wb_b,wb_g,wb_r]`
      walk/                frame_0000.jpg ...  the traveller's camera at 10 Hz
        walk.csv           `image,stamp_s,x_px,y_px,heading_deg,fov_deg,x_m,y_m,height_m,
                            pitch_deg,width,height[,gain,noise_sigma,wb_b,wb_g,wb_r]`

The bracketed columns exist only where the options ask for them (``white_balance``
> 0 for queries, ``walk_lighting`` for the walk): ``wb_*`` are the per-channel
gains applied after ``gain``; readers should default them to 1 (and a walk's
``gain`` to 1, ``noise_sigma`` to 0).

Conventions
-----------
* Floor-plan pixels ``x_px`` right, ``y_px`` down; ``heading_deg``: 0 = +x_px,
  clockwise (DESIGN.md); metres (``_m``) are the ROS ``map`` frame of
  :class:`unav_ros.geometry.FloorPlanFrame` (origin at the plan's bottom-left,
  ``y`` up): ``x_m = x_px * mpp``, ``y_m = (floorplan_height_px - y_px) * mpp``.
  Heights ``z`` / ``height_m`` are above the floor.
* Panoramas: the DESIGN.md equirectangular convention (:mod:`unav_ros.cameras`):
  column ``u`` of a frame with ``yaw_deg`` Y looks at heading
  ``Y + (u / W - 0.5) * 360``, row ``v`` at elevation ``(0.5 - v / H) * 180``
  deg (pixel centres at integer coordinates). The panorama camera frame is the
  OpenCV frame (x right, y down, z forward) of the centre column at the
  horizon: a perspective view cut from it turned ``a`` deg right and pitched
  ``p`` up has rotation ``cameras.view_rotation(a, p)`` relative to it
  (``cameras.slice_panorama`` does the exact remap).
* Perspective images: exact pinholes, square pixels, principal point at the
  image centre ``((W-1)/2, (H-1)/2)`` in OpenCV pixel coordinates, focal
  ``focal_px = W / (2 tan(fov_deg / 2))`` (horizontal FOV over the full width),
  no distortion; ``heading_deg`` is the optical axis' floor-plan heading;
  ``pitch_deg`` (up positive) and ``roll_deg`` (``cameras.view_rotation``) are 0
  unless generated with ``--query-tilt`` (rotation
  ``cameras.camera_rotation(heading_deg, pitch_deg, roll_deg)``).
* Queries: each test point has several headings; FOV drawn per image from
  ``fov_deg_range`` (the localizer must not be told it), camera height drawn
  from 1.35-1.65 m, then exposure ``gain``, Gaussian ``blur_sigma`` (px, 0 = none)
  (then white balance ``wb_*`` where generated) and sensor noise
  ``noise_sigma`` (grey levels) applied in that order. Test points are at least
  0.5 m (``query_min_pano_m``) from every mapping panorama, at most
  ``query_max_pano_m`` from the nearest one where set, and 0.6 m from walls
  and furniture.
* Mapping walk: an Euler tour of the corridors that enters every room and the
  dead end; a panorama every 3.5 m (small; 1.5 m medium) on the first pass of
  each corridor (``pano_spacing_m`` where set), zig-zagging 0.35 m across it,
  plus two in every room (or ``room_panoramas``: 1-3) and one at the dead end;
  camera 1.6 m (+-3 cm) high, yaw along the walk +-6 deg. Panoramas are clean
  renders (no gain, noise or white balance).
* Walk: a route between two destinations at ``speed_m_s`` sampled at ``rate_hz``;
  ``stamp_s`` from 0; the heading turns towards the walking direction at most
  120 deg/s plus +-2 deg head sway.

SLAM frame and T
----------------
``trajectory.tum`` is what OpenVSLAM / stella_vslam would write: camera-to-world
poses (``t`` = camera centre, quaternion of ``R`` camera -> SLAM) of the
panorama camera frame above, in a SLAM frame that is the first panorama's
camera frame (``y`` vertical, pointing down; ``z`` along the first yaw) scaled
by an arbitrary factor: ``p_slam = scale * R @ (p_floor - origin)`` with
``p_floor = (x_m, y_m, z)``. ``T`` (2x3, Eq. 1) maps SLAM ``(x, z, 1)`` exactly
onto floor-plan pixels (``unav_ros.geometry.apply_floorplan_transform``), and
``geometry.camera_heading_deg(T, R)`` of a TUM rotation gives that frame's
``yaw_deg``. Stamps are the walking time at 1 m/s.

site.json fields
----------------
``format`` ('unav_sim_site'), ``format_version`` (1), ``seed``, ``size``,
``code_version`` (hash of the generator sources), ``generation_s``;
``meters_per_pixel``, ``floorplan`` (file), ``floorplan_width_px``,
``floorplan_height_px``, ``wall_height_m``, ``door_height_m``;
``walls``: list of ``{id, x0_px, y0_px, x1_px, y1_px, x0_m, y0_m, x1_m, y1_m,
z0_m, z1_m, door, left_space, right_space}`` (zero-thickness centre lines; a wall
with ``door >= 0`` is the lintel above that door, from ``door_height_m`` up;
``left_space``/``right_space`` are space ids left/right of p0->p1 seen from
above in metres, -1 = outside); ``doors``: ``{id, room, name, x_px, y_px,
x0_px, y0_px, x1_px, y1_px, x_m, y_m, width_m}`` (the opening, centre first);
``spaces``: ``{id, name, kind ('corridor'|'room'), rects_m}`` (id 0 = all
corridors); ``destinations``: ``{name, x_px, y_px, x_m, y_m, space}`` (where to
stand in each room, plus 'Elevator' at the dead end); ``T``; ``slam_frame``:
``{scale, R_slam_from_floor, origin_floor_m, slam_from_floor (4x4)}``;
``mapping``: ``{dir, trajectory, poses, count, width, height, camera_height_m,
video}``; ``queries``: ``{dir, csv, count, test_points: [{id, x_px, y_px, x_m,
y_m}], fov_deg_range, tilt_deg}``; ``walk``: ``{dir, csv, count, start, goal, rate_hz,
speed_m_s, fov_deg, width, height, route_length_m, route_px[, lighting: {gain,
noise_sigma, white_balance_bgr}]}``; ``overview``; ``config`` (the configuration's
name: 'default', 'hard' or 'custom'), ``options`` (every
:class:`~unav_ros.sim.options.SimOptions` field; sites older than the options
have neither: read them as the defaults, as :func:`load_site` does),
``furniture``: ``{x0_m, y0_m, x1_m, y1_m, height_m, space, kind}`` boxes (not
walls of the plan; they are extra render segments), ``lookalike_rooms``: pairs
of room ids painted alike. Paths are relative to the site directory.

Harder building (options)
-------------------------
:class:`unav_ros.sim.options.SimOptions` (``unav sim --config hard`` or one
flag per field, e.g. ``--plain-wall-share 0.6``; ``SimOptions()`` is the
original building, byte for byte): plain painted walls on a share of the wall
length (flat paint, faint gradient, skirting, door frames; no posters, signs or
windows), furniture boxes in rooms (low cabinets 0.75-0.95 m with a flat top,
tall wardrobes and shelves 1.8-2.0 m; four short render segments each, clear of
the walking graph, doors, destinations, panoramas and test points), query
exposure gain and noise ranges, white balance of queries and walk, degraded
walk frames, corridor panorama spacing, 1-3 panoramas per room, a min / max
test-point distance to the nearest panorama, look-alike room pairs (same wall,
floor and ceiling texture seeds) and the floor-plan style ('architect'). The
'hard' configuration: plain share 0.6, 1-3 boxes per room, gain 0.55-1.45,
noise 2-6, white balance +-0.2, walk lighting on, corridor spacing 7 m, 1-3
panoramas per room, test points 1-3 m from the nearest panorama, 2 look-alike
pairs, architect plan. New randomness comes from streams of its own.

Python API
----------
:func:`generate_site`, :func:`load_site` -> :class:`Site` (walls in metres and
pixels, doors, destinations, ``meters_per_pixel``, ``floorplan_height_px``,
``T``, ``slam``, ``options`` / ``sim_options`` / ``config``,
``table('mapping'|'queries'|'walk')`` for the CSVs),
:func:`render_perspective` and :func:`render_panorama` (new views at any
floor-plan pose, also as ``Site`` methods; deterministic, the same renderer
and options that wrote the stored images), and :func:`cached_site` (what the
``small_site`` test fixture uses; ``config='hard'`` for the hard building).
``unav sim --bench`` (or ``python -m unav_ros.sim.bench``) times the renderer.
"""

from unav_ros.sim.cache import cached_site
from unav_ros.sim.generate import generate_site
from unav_ros.sim.site_dir import load_site, render_panorama, render_perspective, Site, SiteError

__all__ = ['cached_site', 'generate_site', 'load_site', 'render_panorama', 'render_perspective',
           'Site', 'SiteError']
