"""The batched step: move obstacles, drive every robot, sense, score — one compiled call.

``step_batch`` advances all active envs of a batch by one control period; ``observe_batch``
fills the observation of freshly reset envs. Both loop over envs inside numba, so a batch of
1024 costs one Python call. Layouts of ``state``, ``params`` and the outputs are the
constants in ``kernels.py``.
"""

from __future__ import annotations

import math

from lab.sim.batch_arrays import Beams, Shapes
from lab.sim.geodesic import field_distance
from lab.sim.jit import kernel
from lab.sim.kernels import (
    A_HH,
    A_HW,
    GRID_NX,
    GRID_NY,
    N_BODIES,
    N_BOXES,
    N_CIRCLES,
    N_SEGS,
    OUT_COLLISION,
    OUT_GOAL,
    OUT_NONE,
    OUT_TIMEOUT,
    P_DT,
    P_FIRST,
    P_FULL,
    P_GOAL,
    P_GSCALE,
    P_MAXSTEPS,
    P_RADIUS,
    P_RMAX,
    P_RMIN,
    P_SPACING,
    P_VMAX,
    P_VMIN,
    P_WMAX,
    S_A0,
    S_A1,
    S_DPATH,
    S_DPREV,
    S_GX,
    S_GY,
    S_PATH,
    S_STEPS,
    S_X,
    S_Y,
    S_YAW,
    T_ANGULAR,
    T_COLLISION,
    T_FORWARD,
    T_GOAL,
    T_PATH,
    T_PROGRESS,
    T_PROXIMITY,
    T_TIME,
    cast_beams,
    clearance_at,
    wrap,
)
from lab.sim.movers import move_bodies


@kernel
def env_shapes(scene, i):
    """Env i's obstacles and arena (views of the scene's row i) as a ``Shapes``."""
    counts, arena = scene.counts, scene.arena
    return Shapes(
        scene.circles[i],
        scene.boxes[i],
        scene.segs[i],
        scene.seg_poly[i],
        counts[i, N_CIRCLES],
        counts[i, N_BOXES],
        counts[i, N_SEGS],
        arena[i, A_HW],
        arena[i, A_HH],
    )


@kernel
def lidar_beams(setup):
    """The batch's LiDAR beams (shared by every env) as a ``Beams``."""
    params = setup.params
    return Beams(
        setup.cos_a,
        setup.sin_a,
        params[P_FIRST],
        params[P_SPACING],
        params[P_FULL] > 0.5,
        params[P_RMAX],
    )


@kernel
def _sense(i, state, sh, beams, setup, out):
    """Cast the LiDAR and write env i's ranges and observation (the previous action only
    when ``out.obs`` has room for it); ``sh``: env i's shapes. Returns (clearance to
    anything, noise-free nearest range)."""
    params, noise, scratch = setup.params, setup.noise, setup.scratch
    ranges_out, obs_out = out.ranges, out.obs
    n = beams.cos_a.shape[0]
    x, y, yaw = state[i, S_X], state[i, S_Y], state[i, S_YAW]
    rmin, rmax = params[P_RMIN], beams.rmax
    clear, clear_obs = clearance_at(x, y, sh)
    nearest = cast_beams(x, y, yaw, sh, beams, scratch)
    t = scratch[2]
    if clear_obs <= 0.0:
        nearest = 0.0
    for k in range(n):
        r = 0.0 if clear_obs <= 0.0 else t[k]
        if r < rmax:
            r = r + noise[i, k]
        r = min(max(r, rmin), rmax)
        ranges_out[i, k] = r
        obs_out[i, k] = r / rmax
    gx, gy = state[i, S_GX] - x, state[i, S_GY] - y
    d = math.hypot(gx, gy)
    c, s = math.cos(yaw), math.sin(yaw)
    scale = params[P_GSCALE] if params[P_GSCALE] > 0.0 else math.hypot(2.0 * sh.hw, 2.0 * sh.hh)
    obs_out[i, n] = min(d / scale, 1.0)
    obs_out[i, n + 1] = (-s * gx + c * gy) / d if d > 0 else 0.0
    obs_out[i, n + 2] = (c * gx + s * gy) / d if d > 0 else 1.0
    if obs_out.shape[1] == n + 5:
        obs_out[i, n + 3] = state[i, S_A0]
        obs_out[i, n + 4] = state[i, S_A1]
    return clear, nearest


@kernel
def observe_batch(idx, state, scene, setup, out):
    """Observation of the envs listed in ``idx`` (after a reset)."""
    beams = lidar_beams(setup)
    for i in idx:
        _sense(i, state, env_shapes(scene, i), beams, setup, out)


@kernel
def step_batch(active, actions, state, scene, setup, out):
    """One control period for every env with ``active[i]``: obstacles move, the robot drives
    the exact arc of (v, ω) times this step's speed factors (``setup.speed``; the reward's
    terms read the commanded v, ω) — checked for contact every half radius along the way — then
    the LiDAR, the goal test, the reward terms and the outcome. ``scene.field``/``grid`` hold
    each env's geodesic distance field and its (nx, ny); read only when path_progress weighs."""
    counts, field, grid = scene.counts, scene.field, scene.grid
    params, weights = setup.params, setup.weights
    beams = lidar_beams(setup)
    terms_out, reward_out, outcome_out = out.terms, out.rewards, out.outcomes
    vmin, vmax, wmax, radius, dt = (
        params[P_VMIN],
        params[P_VMAX],
        params[P_WMAX],
        params[P_RADIUS],
        params[P_DT],
    )
    geodesic = weights[T_PATH] != 0.0
    for i in range(state.shape[0]):
        if not active[i]:
            continue
        a0 = min(max(actions[i, 0], -1.0), 1.0)
        a1 = min(max(actions[i, 1], -1.0), 1.0)
        v = vmin + (a0 + 1.0) * 0.5 * (vmax - vmin)
        w = a1 * wmax
        v_drive = v * setup.speed[i, 0]  # the speed error: what the wheels really do
        w_drive = w * setup.speed[i, 1]
        sh = env_shapes(scene, i)
        if counts[i, N_BODIES] > 0:
            move_bodies(scene, i, dt)
        x0, y0, yaw0 = state[i, S_X], state[i, S_Y], state[i, S_YAW]
        n_sub = max(1, int(math.ceil(abs(v_drive) * dt / (0.5 * radius))))  # noqa: RUF046 (numba: float)
        collided = False
        x, y, yaw, travelled = x0, y0, yaw0, 0.0
        for sub in range(1, n_sub + 1):
            h = dt * sub / n_sub
            half = 0.5 * w_drive * h
            sinc = math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0
            chord = v_drive * h * sinc
            x = x0 + chord * math.cos(yaw0 + half)
            y = y0 + chord * math.sin(yaw0 + half)
            yaw = wrap(yaw0 + w_drive * h)
            travelled = abs(v_drive) * h
            if sub < n_sub and clearance_at(x, y, sh)[0] <= radius:
                collided = True
                break
        state[i, S_X], state[i, S_Y], state[i, S_YAW] = x, y, yaw
        state[i, S_A0], state[i, S_A1] = a0, a1
        state[i, S_PATH] += travelled
        state[i, S_STEPS] += 1.0
        clear, nearest = _sense(i, state, sh, beams, setup, out)
        collided = collided or clear <= radius
        gx, gy = state[i, S_GX], state[i, S_GY]
        d = math.hypot(gx - x, gy - y)
        dpath = 0.0
        if geodesic:
            dpath = field_distance(field[i], grid[i, GRID_NX], grid[i, GRID_NY], x, y, gx, gy)
        reached = (not collided) and d < params[P_GOAL]
        for k in range(terms_out.shape[1]):
            terms_out[i, k] = 0.0
        if collided:
            terms_out[i, T_COLLISION] = 1.0
            outcome_out[i] = OUT_COLLISION
        elif reached:
            terms_out[i, T_GOAL] = 1.0
            outcome_out[i] = OUT_GOAL
        else:
            terms_out[i, T_PROGRESS] = state[i, S_DPREV] - d
            if geodesic:
                terms_out[i, T_PATH] = state[i, S_DPATH] - dpath
            terms_out[i, T_TIME] = 1.0
            terms_out[i, T_PROXIMITY] = max(0.0, 1.0 - nearest)
            terms_out[i, T_ANGULAR] = abs(w) / wmax
            terms_out[i, T_FORWARD] = v / vmax
            limit = params[P_MAXSTEPS]
            outcome_out[i] = OUT_TIMEOUT if limit > 0 and state[i, S_STEPS] >= limit else OUT_NONE
        state[i, S_DPREV] = d
        state[i, S_DPATH] = dpath
        r = 0.0
        for k in range(terms_out.shape[1]):
            r += weights[k] * terms_out[i, k]
        reward_out[i] = r
