"""MPPI's inner loops (numba), each with the numpy code it replaces, behind the backend.

They follow the process's backend (:func:`mcdwa.backend.use` switches them with the
rest); their split into ``numpy_impl`` / ``numba_impl`` primitives is still to do (issue
20). Every kernel is also the reference implementation: without numba the same Python
functions are used through their vectorised numpy twins below (``*_numpy``), which do the
same additions, minima and maxima in the same order, so both backends give the same values
(the trigonometry is done in numpy, outside the kernels, for both).

Shapes: K samples, T time steps. Arrays are float64, C order.
"""

from __future__ import annotations

import math

import numpy as np

from mcdwa.backend import name as backend_name

try:
    import numba
except ImportError:  # the pure-numpy fallback
    numba = None

AVAILABLE = numba is not None


# --------------------------------------------------------------------- motion model
def clamp_velocities(v0, w0, targets, dv, dw, out):
    """Acceleration-limited velocities of every sample, step by step (motion_models.hpp).

    ``out[k, t] = clip(targets[k, t], out[k, t-1] - d, out[k, t-1] + d)`` per axis, with
    ``out[k, -1]`` the current velocity (v0, w0); ``dv``, ``dw`` are (lower, upper)
    velocity changes per step (lower <= 0 <= upper). targets, out: (K, T, 2).
    """
    for k in range(targets.shape[0]):
        v_last, w_last = v0, w0
        for t in range(targets.shape[1]):
            v = min(max(targets[k, t, 0], v_last + dv[0]), v_last + dv[1])
            w = min(max(targets[k, t, 1], w_last + dw[0]), w_last + dw[1])
            out[k, t, 0] = v
            out[k, t, 1] = w
            v_last, w_last = v, w


def propagate(state, controls, dt, dv, dw, clamp, rollouts, driven):
    """The whole rollout of :func:`mcdwa.mppi.motion.propagate` in one pass: velocities
    (acceleration-clamped if ``clamp``), yaw, then x, y with the yaw before each step.
    controls: (K, T, 2); rollouts: (K, T+1, 5) and driven: (K, T, 2) (the velocities,
    contiguous), written."""
    x0, y0, yaw0, v0, w0 = state[0], state[1], state[2], state[3], state[4]
    for k in range(controls.shape[0]):
        x, y, yaw, v_last, w_last = x0, y0, yaw0, v0, w0
        rollouts[k, 0, 0] = x0
        rollouts[k, 0, 1] = y0
        rollouts[k, 0, 2] = yaw0
        rollouts[k, 0, 3] = v0
        rollouts[k, 0, 4] = w0
        for t in range(controls.shape[1]):
            v, w = controls[k, t, 0], controls[k, t, 1]
            if clamp:
                v = min(max(v, v_last + dv[0]), v_last + dv[1])
                w = min(max(w, w_last + dw[0]), w_last + dw[1])
            distance = v * dt
            x += distance * math.cos(yaw)
            y += distance * math.sin(yaw)
            yaw += w * dt
            rollouts[k, t + 1, 0] = x
            rollouts[k, t + 1, 1] = y
            rollouts[k, t + 1, 2] = yaw
            rollouts[k, t + 1, 3] = v
            rollouts[k, t + 1, 4] = w
            driven[k, t, 0] = v
            driven[k, t, 1] = w
            v_last, w_last = v, w


def clamp_velocities_numpy(v0, w0, targets, dv, dw, out):
    v_last = np.full(targets.shape[0], v0)
    w_last = np.full(targets.shape[0], w0)
    for t in range(targets.shape[1]):  # T is small; K is not
        v_last = np.minimum(np.maximum(targets[:, t, 0], v_last + dv[0]), v_last + dv[1])
        w_last = np.minimum(np.maximum(targets[:, t, 1], w_last + dw[0]), w_last + dw[1])
        out[:, t, 0] = v_last
        out[:, t, 1] = w_last


# --------------------------------------------------------------------- smoothing
def savitzky_golay(sequence, history, coefficients):
    """utils::savitskyGolayFilter of one axis, in place, in Nav2's order: each filtered
    value feeds the next window; the left end is padded with ``history`` (4,), the right
    end repeats the control before the last; the last control is not filtered; a sequence
    with fewer than 21 controls is left alone. sequence: (T,)."""
    last = sequence.shape[0] - 1
    if last < 20:
        return
    window = np.empty(9)
    for index in range(last):
        for offset in range(-4, 5):
            j = index + offset
            if j < 0:
                window[offset + 4] = history[4 + j]
            else:
                window[offset + 4] = sequence[min(j, last - 1)]
        total = 0.0
        for i in range(9):
            total += window[i] * coefficients[i]
        sequence[index] = total


# --------------------------------------------------------------------- critics
def velocity_excess(rollouts, low, high, dt, out):
    """Σ_t (max(v - high, 0) + max(low - v, 0)) · dt over points 1..T of each rollout
    (ConstraintCritic; PreferForwardCritic with low 0, high +inf). rollouts (K, T+1, 5)."""
    for k in range(rollouts.shape[0]):
        total = 0.0
        for t in range(1, rollouts.shape[1]):
            v = rollouts[k, t, 3]
            total += (max(v - high, 0.0) + max(low - v, 0.0)) * dt
        out[k] = total


def velocity_excess_numpy(rollouts, low, high, dt, out):
    v = rollouts[:, 1:, 3]
    excess = (np.maximum(v - high, 0.0) + np.maximum(low - v, 0.0)) * dt
    total = np.zeros(len(rollouts))
    for t in range(excess.shape[1]):  # the kernel's order of additions
        total += excess[:, t]
    out[:] = total


def inflation_cost(distance, radius, inflation_radius, scaling):
    """Nav2 InflationLayer::computeCost of a centre distance to the nearest obstacle, m:
    254 inside an obstacle, 253 within the inscribed radius, floor(252 exp(-s (d - r)))
    up to the inflation radius, 0 beyond."""
    if distance <= 0.0:
        return 254.0
    if distance <= radius:
        return 253.0
    if distance > inflation_radius:
        return 0.0
    return math.floor(252.0 * math.exp(-scaling * (distance - radius)))


def cost_critic(clearance, radius, inflation_radius, scaling, near_collision_cost,
                critical_cost, collision_cost, near_goal, out):
    """CostCritic's repulsive cost per sample before the weight (cost_critic.cpp).

    clearance : (K, S) centre distances at the strided trajectory points, m.
    out : (K,) Σ point costs (critical_cost at near-collision points, the cost elsewhere
    unless ``near_goal``), or ``collision_cost`` from the first colliding point on.
    Returns whether every sample collides.
    """
    all_collide = True
    for k in range(clearance.shape[0]):
        total = 0.0
        collide = False
        for s in range(clearance.shape[1]):
            cost = inflation_cost(clearance[k, s], radius, inflation_radius, scaling)
            if cost < 1.0:
                continue
            if cost >= 253.0:  # circular robot: LETHAL, INSCRIBED (and off-map) collide
                total = collision_cost
                collide = True
                break
            if cost >= near_collision_cost:
                total += critical_cost
            elif not near_goal:
                total += cost
        out[k] = total
        all_collide = all_collide and collide
    return all_collide


def obstacles_critic(clearance, radius, inflation_radius, scaling, margin, collision_cost,
                     near_goal, raw, repulsive):
    """ObstaclesCritic's collision / margin cost and repulsion per sample
    (obstacles_critic.cpp); clearance (K, T) centre distances, m. The distance to the
    obstacle is recovered from the cost as Nav2 does, (ln 253 - ln c) / s.
    Returns whether every sample collides."""
    all_collide = True
    for k in range(clearance.shape[0]):
        critical = 0.0
        repulsion = 0.0
        collide = False
        for t in range(clearance.shape[1]):
            cost = inflation_cost(clearance[k, t], radius, inflation_radius, scaling)
            if cost < 1.0:
                continue
            if cost >= 253.0:
                collide = True
                break
            gap = (math.log(253.0) - math.log(cost)) / scaling
            if gap < margin:
                critical += margin - gap
            if not near_goal:
                repulsion += inflation_radius - gap
        raw[k] = collision_cost if collide else critical
        repulsive[k] = repulsion
        all_collide = all_collide and collide
    return all_collide


def closest_path_point(distances, distance, start):
    """utils::findClosestPathPt: the path point whose integrated distance is nearest
    ``distance``, searching forward from ``start``."""
    previous = 0.0 if start == 0 else distances[start]
    for i in range(start + 1, distances.shape[0]):
        current = distances[i]
        if current > distance:
            if distance - previous < current - distance:
                return i - 1
            return i
        previous = current
    return distances.shape[0] - 1


def path_align(px, py, path_x, path_y, distances, valid, out):
    """PathAlignCritic per sample (path_align_critic.cpp): the mean distance from the
    strided trajectory points (px, py: (K, S)) to the path point at the same integrated
    distance along the path, over the points whose path point is valid."""
    for k in range(px.shape[0]):
        travelled = 0.0
        summed = 0.0
        count = 0
        index = 0
        for s in range(1, px.shape[1]):
            dx = px[k, s] - px[k, s - 1]
            dy = py[k, s] - py[k, s - 1]
            travelled += math.sqrt(dx * dx + dy * dy)
            index = closest_path_point(distances, travelled, index)
            if valid[index]:
                ex = path_x[index] - px[k, s]
                ey = path_y[index] - py[k, s]
                summed += math.sqrt(ex * ex + ey * ey)
                count += 1
        out[k] = summed / count if count > 0 else 0.0


def inflation_cost_numpy(distance, radius, inflation_radius, scaling):
    """:func:`inflation_cost` of an array of distances."""
    with np.errstate(over="ignore"):
        decayed = np.floor(252.0 * np.exp(-scaling * (distance - radius)))
    cost = np.where(distance > inflation_radius, 0.0, decayed)
    cost = np.where(distance <= radius, 253.0, cost)
    return np.where(distance <= 0.0, 254.0, cost)


def _before_first(mask):
    """(K, S) bool: True before the first True of each row (all True when there is none)."""
    return np.cumsum(mask, axis=1) == 0


def cost_critic_numpy(clearance, radius, inflation_radius, scaling, near_collision_cost,
                      critical_cost, collision_cost, near_goal, out):
    cost = inflation_cost_numpy(clearance, radius, inflation_radius, scaling)
    collide_at = cost >= 253.0
    before = _before_first(collide_at)
    point = np.where(cost >= near_collision_cost, critical_cost,
                     0.0 if near_goal else cost)
    point = np.where(before & (cost >= 1.0), point, 0.0)
    total = np.zeros(len(cost))
    for s in range(cost.shape[1]):  # the kernel's order of additions
        total += point[:, s]
    collide = collide_at.any(axis=1)
    out[:] = np.where(collide, collision_cost, total)
    return bool(collide.all())


def obstacles_critic_numpy(clearance, radius, inflation_radius, scaling, margin,
                           collision_cost, near_goal, raw, repulsive):
    cost = inflation_cost_numpy(clearance, radius, inflation_radius, scaling)
    collide_at = cost >= 253.0
    counted = _before_first(collide_at) & (cost >= 1.0)
    with np.errstate(divide="ignore"):
        gap = (math.log(253.0) - np.log(np.maximum(cost, 1.0))) / scaling
    critical_point = np.where(counted & (gap < margin), margin - gap, 0.0)
    repulsion_point = np.where(counted & (not near_goal), inflation_radius - gap, 0.0)
    critical, repulsion = np.zeros(len(cost)), np.zeros(len(cost))
    for t in range(cost.shape[1]):
        critical += critical_point[:, t]
        repulsion += repulsion_point[:, t]
    collide = collide_at.any(axis=1)
    raw[:] = np.where(collide, collision_cost, critical)
    repulsive[:] = repulsion
    return bool(collide.all())


def path_align_numpy(px, py, path_x, path_y, distances, valid, out):
    size = distances.shape[0]
    travelled = np.zeros(px.shape[0])
    summed = np.zeros(px.shape[0])
    count = np.zeros(px.shape[0], dtype=np.int64)
    index = np.zeros(px.shape[0], dtype=np.int64)
    for s in range(1, px.shape[1]):
        dx = px[:, s] - px[:, s - 1]
        dy = py[:, s] - py[:, s - 1]
        travelled += np.sqrt(dx * dx + dy * dy)
        # closest_path_point, vectorised: the first point beyond `travelled` after `index`
        first = np.maximum(np.searchsorted(distances, travelled, side="right"), index + 1)
        beyond = first >= size
        first = np.minimum(first, size - 1)
        previous = distances[first - 1]
        nearer_before = travelled - previous < distances[first] - travelled
        index = np.where(beyond, size - 1, np.where(nearer_before, first - 1, first))
        use = valid[index]
        ex = path_x[index] - px[:, s]
        ey = path_y[index] - py[:, s]
        summed += np.where(use, np.sqrt(ex * ex + ey * ey), 0.0)
        count += use
    out[:] = np.where(count > 0, summed / np.maximum(count, 1), 0.0)


if AVAILABLE:  # compiled in place, callees first
    _compile = numba.njit(cache=True, nogil=True)
    clamp_velocities = _compile(clamp_velocities)
    propagate = _compile(propagate)
    velocity_excess = _compile(velocity_excess)
    savitzky_golay = _compile(savitzky_golay)
    inflation_cost = _compile(inflation_cost)
    cost_critic = _compile(cost_critic)
    obstacles_critic = _compile(obstacles_critic)
    closest_path_point = _compile(closest_path_point)
    path_align = _compile(path_align)


#: The functions the MPPI code calls: the compiled kernels with numba, else the numpy twins.
CLAMP_VELOCITIES = COST_CRITIC = OBSTACLES_CRITIC = PATH_ALIGN = PROPAGATE = None
VELOCITY_EXCESS = None


def use_backend(name: str) -> None:
    """Route the MPPI calls to ``"numba"`` (the compiled kernels; needs numba) or
    ``"numpy"`` (the twins); :func:`mcdwa.backend.use` calls it."""
    global CLAMP_VELOCITIES, COST_CRITIC, OBSTACLES_CRITIC, PATH_ALIGN, PROPAGATE
    global VELOCITY_EXCESS
    VELOCITY_EXCESS = (velocity_excess if name == "numba" and AVAILABLE
                       else velocity_excess_numpy)
    PROPAGATE = propagate if name == "numba" and AVAILABLE else None  # numpy: motion.py's code
    if name == "numba" and AVAILABLE:
        CLAMP_VELOCITIES, COST_CRITIC, OBSTACLES_CRITIC, PATH_ALIGN = (
            clamp_velocities, cost_critic, obstacles_critic, path_align)
    elif name == "numpy":
        CLAMP_VELOCITIES, COST_CRITIC, OBSTACLES_CRITIC, PATH_ALIGN = (
            clamp_velocities_numpy, cost_critic_numpy, obstacles_critic_numpy,
            path_align_numpy)
    else:
        raise ValueError(f"backend must be 'numba' (installed: {AVAILABLE}) or 'numpy', "
                         f"got {name!r}")


use_backend(backend_name())
