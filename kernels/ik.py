"""Batched prioritised DLS inverse kinematics along paths in time: one Warp thread per path.

Each thread owns one path (a variant's frames in time order) and keeps every iteration in
registers: it solves every ``coarse_stride``-th frame, each warm-started from the one before, then
the frames between from the interpolation of their coarse neighbours, then runs Gauss–Seidel
sweeps over the path in which every frame's null-space posture is blended with the mean of its
neighbours (one smooth branch in time). The step of one iteration is the three-level
task-priority step of :mod:`warp_percussion.ik` (tips, then butts in the tips' null space, then
the posture in the null space of both), in coordinates scaled by ``W^(-1/2)``.

The task sizes are fixed when the kernel is built: ``3 · hand_count`` tip rows and
``butt_rows · hand_count`` butt rows (0: no butt task).
"""

import functools

import warp as wp

from .articulation import Topology, articulation_funcs
from .cache import cached_kernel
from .step import CPU_COMPILER_FLAGS

__all__ = ["ik_path_kernel", "spd_funcs"]

wp.set_module_options({"enable_backward": False})


@functools.cache
def spd_funcs(size: int):
    """``(vec, mat, factor, solve)`` for symmetric positive-definite systems of ``size``: the types,
    a Cholesky factorisation ``A = L Lᵀ`` (L in the lower triangle) and the solve with it."""
    vec = wp.types.vector(size, dtype=float)
    mat = wp.types.matrix(shape=(size, size), dtype=float)

    @wp.func
    def factor(a: mat) -> mat:
        low = mat()
        for j in range(wp.static(size)):
            d = a[j, j]
            for k in range(wp.static(j)):
                d = d - low[j, k] * low[j, k]
            d = wp.sqrt(wp.max(d, 1.0e-30))
            low[j, j] = d
            for i in range(wp.static(j + 1), wp.static(size)):
                s = a[i, j]
                for k in range(wp.static(j)):
                    s = s - low[i, k] * low[j, k]
                low[i, j] = s / d
        return low

    @wp.func
    def solve(low: mat, b: vec) -> vec:
        y = vec()
        for i in range(wp.static(size)):
            s = b[i]
            for k in range(wp.static(i)):
                s = s - low[i, k] * y[k]
            y[i] = s / low[i, i]
        x = vec()
        for r in range(wp.static(size)):
            i = wp.static(size - 1 - r)
            s = y[i]
            for k in range(wp.static(i + 1), wp.static(size)):
                s = s - low[k, i] * x[k]
            x[i] = s / low[i, i]
        return x

    return vec, mat, factor, solve


@functools.cache
def ik_path_kernel(topology: Topology, butt_rows: int) -> wp.Kernel:
    """The path-solving kernel for ``topology`` with ``butt_rows`` butt-task axes per hand (0-3), built once."""
    funcs = articulation_funcs(topology)
    n, hands = topology.dof_count, topology.hand_count
    stick_bodies = topology.stick_bodies
    actuated = topology.actuated
    r1 = 3 * hands
    r2 = butt_rows * hands
    r = r1 + r2
    vec_n = funcs.vec_n
    vec_r = wp.types.vector(r, dtype=float)
    mat_rn = wp.types.matrix(shape=(r, n), dtype=float)
    vec_r1, mat_r1, factor_1, solve_1 = spd_funcs(r1)
    _, mat_r, factor_r, solve_r = spd_funcs(r)
    vec_r2 = mat_r2 = factor_2 = solve_2 = None  # no butt task
    if r2:
        vec_r2, mat_r2, factor_2, solve_2 = spd_funcs(r2)

    @wp.func
    def tasks(
        # Model:
        root_position: wp.vec3,
        joint_offset: wp.array2d[wp.vec3],
        joint_frame: wp.array2d[wp.mat33],
        stick_tip: wp.array2d[wp.vec3],
        stick_butt: wp.array2d[wp.vec3],
        p: int,
        # Targets:
        tip_target: wp.array2d[wp.vec3],
        butt_target: wp.array2d[wp.vec3],
        butt_axis: wp.array2d[wp.vec3],
        f: int,
        # State in:
        q: vec_n,
    ):
        """Task Jacobian (tip rows, then butt rows) [m/rad] and task errors [m] at ``q``."""
        rot_rows, pos, axis = funcs.forward_kinematics(root_position, joint_offset, joint_frame, p, q)
        jac = mat_rn()
        err = vec_r()
        for h in range(wp.static(hands)):
            tip = funcs.stick_point(rot_rows, pos, wp.static(stick_bodies[h]), stick_tip[p, h])
            jt = wp.static(funcs.stick_jacobian[h])(pos, axis, tip)
            e = tip_target[f, h] - tip
            for c in range(3):
                err[3 * h + c] = e[c]
                for i in range(n):
                    jac[3 * h + c, i] = jt[i, c]
            if wp.static(butt_rows > 0):
                butt = funcs.stick_point(rot_rows, pos, wp.static(stick_bodies[h]), stick_butt[p, h])
                jb = wp.static(funcs.stick_jacobian[h])(pos, axis, butt)
                eb = butt_target[f, h] - butt
                for a in range(wp.static(butt_rows)):
                    direction = butt_axis[p, a]
                    row = wp.static(r1) + wp.static(butt_rows) * h + a
                    err[row] = wp.dot(direction, eb)
                    for i in range(n):
                        jac[row, i] = wp.dot(direction, jb[i])
        return jac, err

    @wp.func
    def row_dot(x: mat_rn, a: int, v: vec_n) -> float:
        """Row ``a`` of ``x`` dotted with ``v``."""
        s = float(0.0)
        for i in range(n):
            s = s + x[a, i] * v[i]
        return s

    @wp.func
    def rows_times(x: mat_rn, first: int, count: int, y: vec_r) -> vec_n:
        """``Σ_k y[k] · x[first + k]`` over ``count`` rows: a transposed product."""
        out = vec_n()
        for k in range(count):
            for i in range(n):
                out[i] = out[i] + x[first + k, i] * y[k]
        return out

    @wp.func
    def priority_step(
        jac: mat_rn, err: vec_r, scale: vec_n, pull: vec_n, damping: float, butt_damping: float
    ) -> vec_n:
        """``Δq = W^(-1/2) (Δz₁ + N₁Δz₂ + N₁₂ pull)`` in the scaled coordinates (``scale = W^(-1/2)``,
        zero for joints that sit this step out)."""
        js = mat_rn()
        for a in range(r):
            for i in range(n):
                js[a, i] = jac[a, i] * scale[i]
        gram = mat_r()  # S Sᵀ of all task rows S = J W^(-1/2); its leading block is the tips'
        for a in range(r):
            for b in range(a + 1):
                s = float(0.0)
                for i in range(n):
                    s = s + js[a, i] * js[b, i]
                gram[a, b] = s
                gram[b, a] = s
        # level 1: the tips
        a1 = mat_r1()
        e1 = vec_r1()
        for a in range(r1):
            for b in range(r1):
                a1[a, b] = gram[a, b]
            a1[a, a] = a1[a, a] + damping * damping
            e1[a] = err[a]
        low_1 = factor_1(a1)
        y1 = solve_1(low_1, e1)
        y = vec_r()
        for a in range(r1):
            y[a] = y1[a]
        dz = rows_times(js, 0, r1, y)
        # level 2: the butts, inside the tips' null space N₁ = I − J₁⁺J₁: M = J₂N₁ row by row
        if wp.static(r2 > 0):
            m = mat_rn()
            for b in range(r2):
                g = vec_r1()
                for a in range(r1):
                    g[a] = gram[a, r1 + b]
                c = solve_1(low_1, g)
                for i in range(n):
                    s = js[r1 + b, i]
                    for a in range(r1):
                        s = s - c[a] * js[a, i]
                    m[b, i] = s
            a2 = mat_r2()
            e2 = vec_r2()
            for b in range(r2):
                for d in range(r2):
                    s = float(0.0)
                    for i in range(n):
                        s = s + m[b, i] * m[d, i]
                    a2[b, d] = s
                a2[b, b] = a2[b, b] + butt_damping * butt_damping
                e2[b] = err[r1 + b] - row_dot(js, r1 + b, dz)
            y2 = solve_2(factor_2(a2), e2)
            y = vec_r()
            for b in range(r2):
                y[b] = y2[b]
            u = rows_times(m, 0, r2, y)
            ju = vec_r1()
            for a in range(r1):
                ju[a] = row_dot(js, a, u)
            w1 = solve_1(low_1, ju)
            y = vec_r()
            for a in range(r1):
                y[a] = w1[a]
            dz = dz + u - rows_times(js, 0, r1, y)
        # level 3: the posture, inside the null space of all tasks
        ar = gram
        sx = vec_r()
        for a in range(r):
            ar[a, a] = ar[a, a] + damping * damping
            sx[a] = row_dot(js, a, pull)
        left = pull - rows_times(js, 0, r, solve_r(factor_r(ar), sx))
        step = vec_n()
        for i in range(n):
            step[i] = (dz[i] + left[i]) * scale[i]
        return step

    @wp.func
    def iterate(
        jac: mat_rn,
        err: vec_r,
        q: vec_n,
        goal: vec_n,
        sqrt_weight: vec_n,
        lower: vec_n,
        upper: vec_n,
        rest: vec_n,
        damping: float,
        butt_damping: float,
        posture_gain: float,
        max_step: float,
    ):
        """One iteration from ``q``: the step (joints a step would push past a limit sit it out, up to
        three times), applied and clamped. Returns the new angles and the step's largest entry [rad]."""
        scale = vec_n()
        for i in range(wp.static(n)):
            if wp.static(actuated[i]):
                scale[i] = 1.0 / sqrt_weight[i]
        step = vec_n()
        for _attempt in range(3):
            pull = vec_n()
            for i in range(n):
                if scale[i] > 0.0:
                    pull[i] = posture_gain * (goal[i] - q[i]) * sqrt_weight[i]
            step = priority_step(jac, err, scale, pull, damping, butt_damping)
            largest = float(0.0)
            for i in range(n):
                largest = wp.max(largest, wp.abs(step[i]))
            shrink = wp.min(1.0, max_step / wp.max(largest, 1.0e-12))
            blocked = int(0)
            for i in range(n):
                step[i] = step[i] * shrink
                if q[i] + step[i] < lower[i] or q[i] + step[i] > upper[i]:
                    if scale[i] > 0.0:
                        scale[i] = 0.0
                    blocked = 1
            if blocked == 0:
                break
        out = vec_n()
        largest = float(0.0)
        for i in range(wp.static(n)):
            if wp.static(actuated[i]):
                out[i] = wp.clamp(q[i] + step[i], lower[i], upper[i])
            else:
                out[i] = rest[i]
            largest = wp.max(largest, wp.abs(step[i]))
        return out, largest

    @wp.func
    def largest_tip_error(err: vec_r) -> float:
        worst = float(0.0)
        for a in range(wp.static(r1)):
            worst = wp.max(worst, wp.abs(err[a]))
        return worst

    @wp.func
    def load(values: wp.array2d[float], row: int) -> vec_n:
        x = vec_n()
        for i in range(wp.static(n)):
            x[i] = values[row, i]
        return x

    # forward only; loops over joints and task rows stay loops (small code: quick to compile)
    @cached_kernel((topology, butt_rows), max_unroll=1, cpu_compiler_flags=CPU_COMPILER_FLAGS)
    def solve_paths(
        # Model (one character per path):
        root_position: wp.array[wp.vec3],
        joint_offset: wp.array2d[wp.vec3],
        joint_frame: wp.array2d[wp.mat33],
        stick_tip: wp.array2d[wp.vec3],
        stick_butt: wp.array2d[wp.vec3],
        joint_lower: wp.array2d[float],
        joint_upper: wp.array2d[float],
        joint_rest: wp.array2d[float],
        # Problem (frames of all paths, path after path):
        frame_start: wp.array[int],
        frame_count: wp.array[int],
        tip_target: wp.array2d[wp.vec3],
        butt_target: wp.array2d[wp.vec3],
        butt_axis: wp.array2d[wp.vec3],
        posture: wp.array2d[float],
        sqrt_weight: wp.array2d[float],
        # Settings:
        path_offset: int,
        coarse_stride: int,
        first_iterations: int,
        frame_iterations: int,
        smoothing_sweeps: int,
        smoothing: float,
        tolerance: float,
        damping: float,
        butt_damping: float,
        posture_gain: float,
        sweep_gain: float,
        max_step: float,
        # out:
        q_out: wp.array2d[float],
        tip_out: wp.array2d[wp.vec3],
        butt_out: wp.array2d[wp.vec3],
        iterations_out: wp.array[int],
    ):
        p = wp.tid() + path_offset
        start = frame_start[p]
        count = frame_count[p]
        root = root_position[p]
        lower = load(joint_lower, p)
        upper = load(joint_upper, p)
        rest = load(joint_rest, p)
        sqrt_w = load(sqrt_weight, p)
        # pass 0: the coarse frames (every `coarse_stride`-th and the last), the first from the posture,
        # each next one warm-started from the one before;
        # pass 1: the frames between, each from the interpolation of its coarse neighbours;
        # passes 2, 3, ...: Gauss–Seidel sweeps, alternately backward and forward, the posture blended
        # with the mean of the frame's neighbours: one iteration per frame, the last to convergence
        total = int(0)
        for stage in range(2 + smoothing_sweeps):
            for j in range(count):
                k = j
                if stage % 2 == 0 and stage > 0:
                    k = count - 1 - j
                is_coarse = k % coarse_stride == 0 or k == count - 1
                if stage < 2 and (stage == 0) != is_coarse:
                    continue
                f = start + k
                goal = load(posture, f)
                q = goal
                if stage == 0 and k > 0:
                    q = load(q_out, start + ((k - 1) // coarse_stride) * coarse_stride)
                most = first_iterations
                if stage == 1:
                    a = start + (k // coarse_stride) * coarse_stride
                    b = wp.min(a + coarse_stride, start + count - 1)
                    u = float(f - a) / float(b - a)
                    for i in range(n):
                        q[i] = (1.0 - u) * q_out[a, i] + u * q_out[b, i]
                    most = frame_iterations
                gain = posture_gain
                if stage >= 2:
                    q = load(q_out, f)
                    most = 1
                    if stage < 1 + smoothing_sweeps:
                        gain = sweep_gain
                    else:  # the last sweep at the posture gain, each frame to convergence: the tips settle
                        most = frame_iterations
                    if count > 2:
                        before = wp.max(f - 1, start)
                        after = wp.min(f + 1, start + count - 1)
                        for i in range(n):
                            goal[i] = (1.0 - smoothing) * goal[i] + smoothing * 0.5 * (
                                q_out[before, i] + q_out[after, i])
                for i in range(wp.static(n)):
                    if wp.static(not actuated[i]):
                        q[i] = rest[i]
                moved = float(1.0)
                for it in range(most):
                    jac, err = tasks(root, joint_offset, joint_frame, stick_tip, stick_butt, p, tip_target,
                                     butt_target, butt_axis, f, q)
                    if most > 1 and it > 0 and (moved < 1.0e-4 or stage > 0 and largest_tip_error(err) < tolerance):
                        break
                    q, moved = iterate(jac, err, q, goal, sqrt_w, lower, upper, rest, damping, butt_damping,
                                       gain, max_step)
                    total = total + 1
                for i in range(n):
                    q_out[f, i] = q[i]
        iterations_out[p] = total
        # the sticks where the solved angles put them
        for k in range(count):
            f = start + k
            rot_rows, pos, axis = funcs.forward_kinematics(root, joint_offset, joint_frame, p, load(q_out, f))
            for h in range(wp.static(hands)):
                tip_out[f, h] = funcs.stick_point(rot_rows, pos, wp.static(stick_bodies[h]), stick_tip[p, h])
                butt_out[f, h] = funcs.stick_point(rot_rows, pos, wp.static(stick_bodies[h]), stick_butt[p, h])

    return solve_paths
