"""The SSR march (survey II.A, Algorithm 1): a reflective pixel's mirror ray walked in screen
space against the depth buffer, linearly or through the Hi-Z pyramid (:mod:`warpwater.render.hiz`);
:mod:`warpwater.render.ssr` runs it per pixel.

**March** (per reflective pixel): v = normalize(p - c), r = v - 2 (v . n) n. A ray with
r . forward <= 0 turns toward the camera: fallback. Otherwise the world segment
p .. p + r D (D = ``max_distance``) is projected to pixels q0 .. q1 and walked in screen space
``stride`` pixels per step for at most ``max_steps`` steps; at screen parameter s the ray point
is perspective-correct, X(s) = lerp(p / z0, (p + r D) / z1, s) / lerp(1 / z0, 1 / z1, s) (z the
view depth), and its distance |X(s) - c| is compared with the depth buffer at that pixel. A
**hit** is depth <= |X - c| <= depth + ``thickness`` + (the distance the ray's |X - c| grew in
that step, so a coarse stride cannot step over a surface); then ``refine_steps`` bisections between
the last two samples (above / below the depth buffer) locate it, and the colour buffer is read
there (nearest pixel). Leaving the screen or reaching s = 1 / ``max_steps`` without a hit is a
miss. That is ``method="linear"``; the default ``method="hiz"`` walks the same reach
(``max_steps`` x ``stride`` pixels) through a pyramid of the depth buffer's (and the water
distance's) minimum over 2^L x 2^L blocks: a block the ray crosses entirely in front of its
minimum depth (the ray's distance is convex along it, so its largest value over the block is
at an end) holds no hit and is skipped, the level going up; otherwise the level goes down, and
at level 0 each pixel the ray crosses is tested with the ray's distance over the whole pixel
(entry to exit), so a surface crossed mid-pixel is found too (Uludag, "Hi-Z Screen-Space Cone-
Traced Reflections", GPU Pro 5, for the min-pyramid traversal).

Status codes (``STATUS_*``, shared with the planar pass): 0 not reflective, 1 SSR hit, 2 miss,
3 left the screen, 4 toward camera, 5 the Hi-Z march spent its ``max_iterations`` cell visits
before its reach (a miss).
"""

import warp as wp

from .camera import Camera
from .hiz import hiz_offset
from .optics import reflect

STATUS_NONE = 0
STATUS_HIT = 1
STATUS_MISS = 2
STATUS_OFFSCREEN = 3
STATUS_TOWARD_CAMERA = 4
STATUS_OUT_OF_STEPS = 5


@wp.struct
class SSROptions:
    max_steps: int
    stride: float
    thickness: float
    refine_steps: int
    max_distance: float
    edge_fade: float
    hiz_levels: int
    """Levels of the min-depth pyramid the march may skip through (0: the linear march)."""
    max_iterations: int
    """Most pyramid cells a Hi-Z march visits."""
    hiz_pitch: int
    """Padded pixel columns of the pyramid (:class:`~warpwater.render.hiz.HiZ`)."""
    hiz_cells: int
    """Padded pixels of the pyramid, pitch x rows."""


@wp.func
def view_reflection(cam: Camera, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Mirror direction r = v - 2 (v . n) n of the view ray v = normalize(p - c) (n faced to v)."""
    v = wp.normalize(p - cam.position)
    nn = n
    if wp.dot(nn, v) > 0.0:
        nn = -nn
    return reflect(v, nn)


@wp.func
def march_distance_height(a: wp.vec3, e: wp.vec3, iz0: float, diz: float, cy: float, s: float):
    """(|X(s) - c|, X(s)_y) of the perspective-correct ray point at screen parameter s,
    X(s) = ((1 - s) p0 / z0 + s p1 / z1) / ((1 - s) / z0 + s / z1), with one division:
    X(s) - c = (a + s e) / (iz0 + s diz), a = (p0 - c) / z0, e = (p1 - c) / z1 - a,
    diz = 1 / z1 - 1 / z0."""
    u = a + s * e
    inv = 1.0 / (iz0 + s * diz)
    return wp.length(u) * inv, cy + u[1] * inv


@wp.func
def above_water(cam: Camera, y: float, rd: float, water_top: float, pixel_angle: float) -> bool:
    """True if no pixel can see water in front of X (height ``y``, camera distance ``rd``): the
    camera and X are above the highest water point seen (``water_top``), X by a margin of
    2 |X - c| x the pixel angle (pixel-centre vs exact view ray). Along a view ray from a camera
    above all visible water the height falls, so a point higher than the water seen at its
    pixel lies in front of it."""
    if cam.position[1] <= water_top:
        return False
    return y > water_top + 2.0 * pixel_angle * rd


@wp.func
def edge_weight(row: float, col: float, h: int, w: int, fade: float) -> float:
    if fade <= 0.0:
        return 1.0
    e = wp.min(wp.min(row, float(h) - row), wp.min(col, float(w) - col))
    x = wp.clamp(e / (fade * float(wp.min(h, w))), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@wp.struct
class MarchResult:
    """Outcome of a march: ``s_hit`` >= 0 on a hit (else ``status`` says why not), the last
    sample in front of the depth buffer ``s_prev`` and the hit's thickness slack."""

    status: int
    s_hit: float
    s_prev: float
    slack: float


@wp.func
def _march_miss(status: int) -> MarchResult:
    m = MarchResult()
    m.status = status
    m.s_hit = -1.0
    m.s_prev = 0.0
    m.slack = 0.0
    return m


@wp.func
def linear_march(cam: Camera, depth: wp.array2d(dtype=float), water_depth: wp.array2d(dtype=float),
                 opts: SSROptions, a: wp.vec3, e: wp.vec3, iz0: float, diz: float, q0: wp.vec3,
                 dr: float, dc: float, ds: float) -> MarchResult:
    """Samples every ``stride`` pixels, at most ``max_steps`` (module docstring)."""
    h = cam.height
    w = cam.width
    st = STATUS_MISS
    s_prev = float(0.0)
    s_hit = float(-1.0)
    done = int(0)
    rd_prev = wp.length(a) / iz0
    slack = float(0.0)
    for k in range(opts.max_steps):
        if done != 0:
            break
        s = wp.min(float(k + 1) * ds, 1.0)
        row = q0[0] + s * dr
        col = q0[1] + s * dc
        if row < 0.0 or col < 0.0 or row >= float(h) or col >= float(w):
            st = STATUS_OFFSCREEN
            done = 1
        else:
            sd = depth[int(row), int(col)]
            rd, _y = march_distance_height(a, e, iz0, diz, cam.position[1], s)
            if rd > water_depth[int(row), int(col)] and s > 0.0:
                done = 1  # the ray went under the water surface seen there: a miss
            # thickness test, widened by the depth the ray advanced in this step
            slack = opts.thickness + (rd - rd_prev)
            if done != 0:
                s_hit = -1.0
            elif rd >= sd and rd <= sd + slack:
                s_hit = s
                done = 1
            elif s >= 1.0:
                done = 1
            else:
                s_prev = s
                rd_prev = rd
    m = _march_miss(st)
    if s_hit >= 0.0:
        m.s_hit = s_hit
        m.s_prev = s_prev
        m.slack = slack
    return m


@wp.func
def hiz_cell(hiz: wp.array(dtype=wp.vec3), opts: SSROptions, level: int, r: int, c: int) -> wp.vec3:
    """Cell (r, c) of pyramid level L >= 1 (rows of ``hiz_pitch`` / 2^L cells)."""
    return hiz[hiz_offset(opts.hiz_cells, level) + r * (opts.hiz_pitch >> level) + c]


CLIMB_STREAK = wp.constant(3)
"""After this many cells skipped in a row the Hi-Z march climbs two levels a step, not one (a
climb too far costs one step back down; 1080p bench frame: 9.1 -> 7.6 steps a missing ray)."""


@wp.func
def hiz_march(cam: Camera, depth: wp.array2d(dtype=float), water_depth: wp.array2d(dtype=float),
              hiz: wp.array(dtype=wp.vec3), opts: SSROptions, a: wp.vec3, e: wp.vec3, iz0: float, diz: float, q0: wp.vec3,
              dr: float, dc: float, ds: float) -> MarchResult:
    """Hierarchical march (the ray as in :func:`march_distance_height`): at level L the ray's screen cell of 2^L x 2^L pixels is skipped when
    the ray's distance over it (largest at an end: |X - c| is convex along the ray) stays below
    the cell's minimum depth, and below its minimum water distance unless the ray is
    :func:`above_water` of the cell's highest water point at both ends of the cell (its height
    is linear and the margin convex along the ray, so then it is above over the whole cell): no
    pixel of the cell can then pass the hit test or the under-water test; the level then goes
    up one, else down one; at level 0 the pixel gets the linear march's tests (its under-water
    test waived where the ray is above the water of the pixel's level-1 cell). No climb back
    into a cell that failed while the ray is still in it (a cell holding it fails too: a ray
    running beside a silhouette would otherwise go up and down every cell). Reach:
    s <= max_steps x ds, in at most ``max_iterations`` cells (else status 5)."""
    h = cam.height
    w = cam.width
    s_end = wp.min(float(opts.max_steps) * ds, 1.0)
    px = ds / opts.stride  # one pixel in s
    eps = 1.0e-3 * px
    s = ds
    s_prev = float(0.0)
    rd_prev = wp.length(a) / iz0
    level = int(0)
    top = opts.hiz_levels - 1
    cap = opts.max_iterations
    count = int(0)
    pixel_angle = 2.0 * cam.tan_half_fov_y / float(h)
    cy = cam.position[1]
    inv_dr = float(0.0)
    inv_dc = float(0.0)
    if dr != 0.0:
        inv_dr = 1.0 / dr
    if dc != 0.0:
        inv_dc = 1.0 / dc
    # where the ray leaves the screen: no cell is left past it (the next step then reports it)
    s_screen = float(wp.inf)
    if dr > 0.0:
        s_screen = (float(h) - q0[0]) * inv_dr
    elif dr < 0.0:
        s_screen = -q0[0] * inv_dr
    if dc > 0.0:
        s_screen = wp.min(s_screen, (float(w) - q0[1]) * inv_dc)
    elif dc < 0.0:
        s_screen = wp.min(s_screen, -q0[1] * inv_dc)
    # the ray where it enters the current cell (s); the cell is the one holding s + eps
    rd_a, y_a = march_distance_height(a, e, iz0, diz, cy, s)
    streak = int(0)  # cells skipped in a row: from CLIMB_STREAK on the level climbs two at a time
    fail_level = int(-1)  # the last cell that failed its test: no climb back into it
    fail_r = int(0)
    fail_c = int(0)
    while s < s_end and count < cap:
        count += 1
        row = q0[0] + (s + eps) * dr
        col = q0[1] + (s + eps) * dc
        if row < 0.0 or col < 0.0 or row >= float(h) or col >= float(w):
            return _march_miss(STATUS_OFFSCREEN)
        ri = int(row)
        ci = int(col)
        cr = ri >> level
        cc = ci >> level
        size = 1 << level
        s_exit = wp.min(s_end, s_screen)
        if dr > 0.0:
            s_exit = wp.min(s_exit, (float((cr + 1) * size) - q0[0]) * inv_dr)
        elif dr < 0.0:
            s_exit = wp.min(s_exit, (float(cr * size) - q0[0]) * inv_dr)
        if dc > 0.0:
            s_exit = wp.min(s_exit, (float((cc + 1) * size) - q0[1]) * inv_dc)
        elif dc < 0.0:
            s_exit = wp.min(s_exit, (float(cc * size) - q0[1]) * inv_dc)
        s_exit = wp.max(s_exit, s + eps)
        # the ray's camera distance where it leaves this cell (rd_b; rd_a: where it enters)
        rd_b, y_b = march_distance_height(a, e, iz0, diz, cy, s_exit)
        advance = bool(False)
        if level == 0:
            # a hit when [rd_a, rd_b] meets [depth, depth + thickness], also when it crosses mid-pixel
            if rd_a > water_depth[ri, ci]:
                wtop = float(wp.inf)
                if top > 0:
                    wtop = hiz_cell(hiz, opts, 1, ri >> 1, ci >> 1)[2]
                if not above_water(cam, y_a, rd_a, wtop, pixel_angle):
                    return _march_miss(STATUS_MISS)  # under the water seen there
            sd = depth[ri, ci]
            lo_rd = wp.min(rd_a, rd_b)
            hi_rd = wp.max(rd_a, rd_b)
            if hi_rd >= sd and lo_rd <= sd + opts.thickness + wp.max(rd_a - rd_prev, 0.0):
                m = _march_miss(STATUS_HIT)
                m.slack = opts.thickness + (hi_rd - lo_rd) + wp.max(rd_a - rd_prev, 0.0)
                if rd_a >= sd:
                    m.s_hit = s + eps  # inside this pixel (s itself lies on its edge)
                    m.s_prev = s_prev
                else:
                    m.s_hit = s_exit
                    m.s_prev = s + eps
                return m
            s_prev = s + eps
            rd_prev = rd_a
            advance = True
        else:
            v = hiz_cell(hiz, opts, level, cr, cc)
            rmax = wp.max(rd_a, rd_b)
            if rmax < v[0]:
                if rmax <= v[1]:
                    advance = True
                elif above_water(cam, y_a, rd_a, v[2], pixel_angle):
                    advance = above_water(cam, y_b, rd_b, v[2], pixel_angle)
            if advance:
                s_prev = s_exit
                rd_prev = rd_b
            else:
                fail_level = level
                fail_r = cr
                fail_c = cc
                level -= 1
                streak = 0
        if advance:
            s = s_exit
            y_a = y_b
            rd_a = rd_b
            streak += 1
            up = int(1)
            if streak >= CLIMB_STREAK:
                up = 2
            target = wp.min(level + up, top)
            if fail_level > level and fail_level <= target:
                # a cell holding the failed one fails too: climb only once the ray has left it
                if (int(q0[0] + (s + eps) * dr) >> fail_level) == fail_r and (
                        int(q0[1] + (s + eps) * dc) >> fail_level) == fail_c:
                    target = fail_level - 1
            level = target
    if s < s_end:
        return _march_miss(STATUS_OUT_OF_STEPS)
    return _march_miss(STATUS_MISS)
