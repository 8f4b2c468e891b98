"""N-step capture regions of the LIP and the push bound (dcmjax.capture, eqs. (C1)-(C6)).

Compilations are shared: the same shapes are used wherever possible (72 directions,
N = 8, the TORO rectangle; one hexagon setting).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import dcmjax as d
from dcmjax import capture as c
from dcmjax import polygon

B = float(np.sqrt(0.9 / 9.81))
HL, HW = 0.095, 0.0475  # TORO foot half length / half width
FOOT = np.asarray(polygon.rectangle(HL, HW))
LIM = d.StepLimits()
LAT_LO, LAT_HI = 0.18, 0.35  # max(min_width, nominal - max_dy), nominal + max_dy
T1, TS = 0.45, 0.5  # first_dt, step_dt
A1, A = np.exp(-T1 / B), np.exp(-TS / B)
KAPPA = float(c.push_dcm_gain(B, 76.0, 0.1))
N_MAX = 8
DEG = np.arange(0.0, 360.0, 5.0)  # 72 directions; index 18 k <-> 90 k deg
DIRS = np.deg2rad(DEG)
U = np.stack([np.cos(DIRS), np.sin(DIRS)], axis=1)

# a hexagonal foot, other times/limits and a yawed stance foot
HEXA = polygon.convex_hull([[0.1, 0.0], [0.05, 0.04], [-0.06, 0.04], [-0.11, 0.0], [-0.05, -0.05], [0.06, -0.03]])
HEX_LIM = d.StepLimits(max_dx=0.3, max_dy=0.1, min_width=0.15, nominal_width=0.22)
HEX_N, HEX_YAW, HEX_T1, HEX_TS, HEX_B = 3, 0.4, 0.2, 0.35, 0.25


def support(poly, u=U):
    return np.max(np.asarray(poly) @ u.T, axis=0)


def bound(xi, region):
    return np.asarray(c.max_push_bound(jnp.asarray(xi), jnp.asarray(region), KAPPA, jnp.asarray(DIRS)))


def closed_form_support(foot, limits, stance_side, n, a1, a, u=U):
    """(C4): h_F + sum_j a1 a^(j-1) h_{R_j}; step j goes to side -stance (-1)^(j-1)."""
    h = support(foot, u)
    for j in range(1, n + 1):
        side = -stance_side * (-1) ** (j - 1)
        h = h + a1 * a ** (j - 1) * support(c.reachable_region(limits, side), u)
    return h


@pytest.fixture(scope="module")
def regions():
    """K_0..K_8, TORO foot: (right stance, left stance), each (9, 4 + 4*8, 2)."""
    right = c.capture_regions(FOOT, LIM, -1.0, T1, TS, B, N_MAX)
    left = c.capture_regions(FOOT, LIM, 1.0, T1, TS, B, N_MAX)
    return np.asarray(right), np.asarray(left)


@pytest.fixture(scope="module")
def paper():
    return c.paper_setting(n_steps=N_MAX)


def test_push_gain_limit_and_simulation():
    m, tau = 76.0, 0.1
    assert np.isclose(KAPPA, B**2 / (m * tau) * (1 - np.exp(-tau / B)), rtol=1e-14)
    assert np.isclose(float(c.push_dcm_gain(B, m, 1e-9)), B / m, rtol=1e-8)
    # LIP with a constant-force push and a constant CoP (RK4 on the CoM): at t >= tau,
    # xi_push - xi_free = e^{t/b} kappa J, i.e. a push-start DCM shift by kappa J
    J, v = 30.0, 0.02
    f = J / tau

    def simulate(push, t_end=0.3, n=3000):  # steps align with tau: force constant per step
        x, h = np.array([0.0, 0.05]), t_end / n
        for k in range(n):
            acc = f / m if push and k * h < tau - 1e-12 else 0.0

            def g(x):
                return np.array([x[1], (x[0] - v) / B**2 + acc])

            k1 = g(x)
            k2 = g(x + h / 2 * k1)
            k3 = g(x + h / 2 * k2)
            k4 = g(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x[0] + B * x[1]

    shift = simulate(True) - simulate(False)
    assert np.isclose(shift, np.exp(0.3 / B) * KAPPA * J, rtol=1e-6)


def test_reachable_region_matches_limit_footstep():
    clip = jax.jit(jax.vmap(lambda p: d.limit_footstep(p, jnp.zeros(3), LIM)))
    for side in (1.0, -1.0):
        r = np.asarray(c.reachable_region(LIM, side))
        assert polygon.area_np(r) > 0
        assert np.allclose(r.min(0), [-0.2, LAT_LO if side > 0 else -LAT_HI])
        assert np.allclose(r.max(0), [0.2, LAT_HI if side > 0 else -LAT_LO])
        # limit_footstep clips into R; points of R stay where they are
        pts = np.random.default_rng(0).uniform(-0.6, 0.6, size=(50, 2))
        pts[:, 1] = side * (np.abs(pts[:, 1]) + 1e-3)
        for p, q in zip(pts, np.asarray(clip(jnp.asarray(pts)))):
            assert polygon.contains_np(r, q, tol=1e-12)
            if polygon.contains_np(r, p):
                assert np.allclose(p, q)


def test_k0_is_the_foot(regions):
    k0 = c.capture_region(FOOT, LIM, -1.0, T1, TS, B, 0)
    assert np.array_equal(np.asarray(k0), FOOT)
    for k in regions:
        assert np.allclose(support(k[0]), support(FOOT), atol=1e-15)
        assert np.isclose(polygon.area_np(k[0]), 4 * HL * HW, rtol=1e-14)


def test_regions_equal_closed_form_support(regions):
    right, left = regions
    assert right.shape == (N_MAX + 1, 4 + 4 * N_MAX, 2)
    for n in range(N_MAX + 1):
        assert np.allclose(support(right[n]), closed_form_support(FOOT, LIM, -1.0, n, A1, A), atol=1e-12)
        assert np.allclose(support(left[n]), closed_form_support(FOOT, LIM, 1.0, n, A1, A), atol=1e-12)
    # capture_region is the last of capture_regions
    assert np.allclose(np.asarray(c.capture_region(FOOT, LIM, -1.0, T1, TS, B, N_MAX)), right[-1], atol=1e-15)


def test_literal_recursion_equals_closed_form():
    """capture_region_recursive ((C3), inside out, in the foot frame, then yawed) and
    capture_regions ((C4)): the same sets, for both stance sides, and both equal to the
    support-function formula."""
    rot = np.asarray(polygon.rotation(HEX_YAW))
    a1, a = np.exp(-HEX_T1 / HEX_B), np.exp(-HEX_TS / HEX_B)
    def recursive(side):
        return c.capture_region_recursive(jnp.asarray(HEXA), HEX_LIM, side, HEX_T1, HEX_TS, HEX_B, HEX_N, HEX_YAW)

    rec = jax.vmap(recursive)(jnp.array([1.0, -1.0]))
    assert rec.shape == (2, 6 + HEX_N * (4 + 6), 2)
    for k_rec, side in zip(np.asarray(rec), (1.0, -1.0)):
        ks = np.asarray(c.capture_regions(HEXA, HEX_LIM, side, HEX_T1, HEX_TS, HEX_B, HEX_N, HEX_YAW))
        assert ks.shape == (HEX_N + 1, 6 + HEX_N * 4, 2)
        for n in range(HEX_N + 1):
            want = closed_form_support(HEXA, HEX_LIM, side, n, a1, a, U @ rot)  # u in the foot frame
            assert np.allclose(support(ks[n]), want, atol=1e-12)
        assert np.allclose(support(k_rec), support(ks[-1]), atol=1e-12)
        assert np.isclose(polygon.area_np(k_rec), polygon.area_np(ks[-1]), rtol=1e-12)


def test_regions_are_convex_ccw_polygons(regions):
    for k in np.concatenate(regions):
        e = np.roll(k, -1, 0) - k
        cross = e[:, 0] * np.roll(e, -1, 0)[:, 1] - e[:, 1] * np.roll(e, -1, 0)[:, 0]
        assert np.all(cross >= -1e-15)
        assert np.isclose(polygon.area_np(k), polygon.area_np(polygon.convex_hull(k)), rtol=1e-12)


def test_nesting_when_stepping_in_place_is_allowed():
    # lat_lo = max(0, 0.2 - 0.25) = 0: the stance centre is in R, so K_N subset K_{N+1}
    lim0 = d.StepLimits(max_dx=0.2, max_dy=0.25, min_width=0.0, nominal_width=0.2)
    ks = np.asarray(c.capture_regions(FOOT, lim0, -1.0, T1, TS, B, N_MAX))
    h = np.stack([support(k) for k in ks])
    assert np.all(np.diff(h, axis=0) >= -1e-15)
    assert np.all(np.diff(h[:, 0]) > 0)


def test_nesting_with_forced_lateral_steps(regions):
    """With min_width > 0 every step is forced sideways: (C4) gives
    h_{N+1} - h_N = a1 a^N h_{R_{N+1}}, >= 0 (nested) exactly where h_R >= 0 (forward,
    backward, toward the swing side) and < 0 toward the stance side."""
    right, _ = regions
    h = np.stack([support(k) for k in right])
    for n in range(N_MAX):
        side = 1.0 * (-1) ** n  # step n+1 of a right stance: left, right, left, ...
        h_r = support(c.reachable_region(LIM, side))
        assert np.allclose(h[n + 1] - h[n], A1 * A**n * h_r, atol=1e-13)
        grow = h_r >= 0
        assert np.all(h[n + 1][grow] >= h[n][grow] - 1e-15)
        assert np.all(h[n + 1][~grow] < h[n][~grow])
    assert np.all(np.diff(h[:, 0]) > 0)  # forward extent grows
    assert np.isclose(right[1][:, 1].min(), A1 * LAT_LO - HW, atol=1e-14)  # right edge of K_1


def test_convergence(regions, paper):
    right, _ = regions
    h = np.stack([support(k) for k in right])
    hr_max = 0.2 + LAT_HI  # max |h_R|
    for n in range(1, N_MAX + 1):
        assert np.max(np.abs(h[n] - h[n - 1])) <= A1 * A ** (n - 1) * hr_max + 1e-15
    # limit K_inf = F (+) a1/(1 - a^2) (R_left (+) a R_right)
    h_inf = support(FOOT) + A1 / (1 - A**2) * (
        support(c.reachable_region(LIM, 1.0)) + A * support(c.reachable_region(LIM, -1.0))
    )
    assert np.max(np.abs(h[N_MAX] - h_inf)) <= A1 * A**N_MAX * hr_max / (1 - A)
    # the push bound in the paper setting: < 0.1 % change from N = 7 to 8 (and 5 to 6)
    xi = paper["xi_rel"]
    j5, j6, j7, j8 = (bound(xi, paper["regions"][n]) for n in (5, 6, 7, 8))
    assert np.all(np.abs(j8 - j7) <= 1e-4 * j8)
    assert np.all(np.abs(j6 - j5) <= 2e-3 * j6)


def test_one_dimensional_closed_form(regions):
    right, _ = regions
    xi = np.array([0.01, 0.03])
    i = [0, 18, 36, 54]  # 0, 90, 180, 270 deg
    j0, j1 = bound(xi, right[0])[i], bound(xi, right[1])[i]
    # zero steps: distance to the foot edges
    assert np.allclose(j0, np.array([HL - 0.01, HW - 0.03, HL + 0.01, HW + 0.03]) / KAPPA, rtol=1e-12)
    # one step (to the left: x in [-max_dx, max_dx], y in [lat_lo, lat_hi]) after T1:
    # forward extent a (max_dx + l) + (1 - a) l, left a (lat_hi + w) + (1 - a) w,
    # right a (lat_lo - w) - (1 - a) w
    fwd = A1 * (0.2 + HL) + (1 - A1) * HL
    left = A1 * (LAT_HI + HW) + (1 - A1) * HW
    right_edge = A1 * (LAT_LO - HW) - (1 - A1) * HW
    want = np.array([fwd - 0.01, left - 0.03, fwd + 0.01, 0.03 - right_edge]) / KAPPA
    assert np.allclose(j1, want, rtol=1e-12)


def test_bound_nonnegative_and_zero_outside(regions):
    k = jnp.asarray(regions[0][N_MAX])
    pts = np.random.default_rng(1).uniform([-0.25, -0.1], [0.25, 0.2], size=(64, 2))
    j = np.asarray(jax.jit(jax.vmap(lambda p: c.max_push_bound(p, k, KAPPA, jnp.asarray(DIRS))))(jnp.asarray(pts)))
    assert np.all(j >= 0) and np.all(np.isfinite(j))
    hull = jnp.asarray(polygon.convex_hull(np.asarray(k)))
    sd = np.asarray(jax.jit(jax.vmap(lambda p: polygon.signed_distance(hull, p)))(jnp.asarray(pts)))
    assert np.any(sd < 0) and np.any(sd > 0)
    assert np.all(j[sd > 1e-12] == 0)  # outside: nothing recoverable
    assert np.all(j[sd < -1e-12] > 0)  # strictly inside: some push in every direction


def _pad(poly, m):
    return np.concatenate([poly, np.repeat(poly[:1], m - len(poly), axis=0)])


def test_ray_exit_against_bisection(regions):
    rng = np.random.default_rng(2)
    m = 40  # every polygon padded to m vertices (zero-length edges): one compilation
    polys = [polygon.convex_hull(rng.normal(size=(12, 2))) for _ in range(4)]
    polys.append(polygon.convex_hull(regions[0][N_MAX]))  # capture region, cleaned for signed_distance
    cases = []
    for poly in polys:
        for _ in range(4):
            o = rng.dirichlet(np.ones(len(poly))) @ poly  # inside
            cases.append((_pad(poly, m), o, rng.normal(size=2) * rng.uniform(0.1, 3.0)))
    ps, os_, ds = (jnp.asarray(np.stack(x)) for x in zip(*cases))
    rays = jax.jit(jax.vmap(c.ray_exit))
    t = np.asarray(rays(ps, os_, ds))
    # brute force: bisection on polygon.signed_distance (<= 0 inside), all cases at once
    sd = jax.jit(jax.vmap(polygon.signed_distance))
    lo, hi = np.zeros(len(cases)), np.full(len(cases), 20.0)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        inside = np.asarray(sd(ps, os_ + mid[:, None] * ds)) <= 0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    assert np.allclose(t, lo, rtol=1e-9, atol=1e-12)
    assert np.all(t > 0)
    # an origin outside: 0
    out = ps.max(axis=1) + 0.1
    assert np.all(np.asarray(rays(ps, out, -jnp.ones_like(ds))) == 0.0)
    # the capture region (many repeated / collinear vertices) = its clean hull
    o = jnp.array([0.03, 0.03])
    te, th = (
        c.max_push_bound(o, jnp.asarray(_pad(p, m)), 1.0, jnp.asarray(DIRS)) for p in (regions[0][N_MAX], polys[-1])
    )
    assert np.allclose(te, th, rtol=1e-12)


def test_vmap_equals_loop(regions):
    k = jnp.asarray(regions[0][N_MAX])
    xi = np.array([0.03, 0.035])
    j = bound(xi, k)
    loop = [float(c.ray_exit(k, jnp.asarray(xi), KAPPA * jnp.asarray(u))) for u in U[::6]]
    assert np.allclose(j[::6], loop, rtol=1e-14)


def test_paper_setting(paper):
    xi = np.asarray(paper["xi_rel"])
    assert paper["stance"][1] < 0  # a right stance
    assert polygon.contains_np(FOOT, xi)  # nominal DCM at push start is over the foot
    assert xi[1] > 0  # moving toward the next (left) foot
    assert np.isclose(float(paper["kappa"]), KAPPA)
    res = c.paper_bound(DEG, n_steps=N_MAX)
    j = np.asarray(res.j_max)
    assert np.allclose(np.asarray(res.xi_rel), xi)
    assert np.allclose(j, bound(xi, paper["regions"][N_MAX]))
    assert np.all(j > 0)
    assert j[18] > j[54]  # left (90 deg, toward the swing foot) > right (270 deg)
    assert j[36] > j[0]  # backward > forward: the DCM is ahead of the foot centre
    # forward bound: K_inf forward extent l + a1 max_dx / (1 - a)
    assert np.isclose(j[0], (HL + A1 * 0.2 / (1 - A) - xi[0]) / KAPPA, rtol=1e-4)
    # allowing to stop (K_0 u ... u K_N) can only increase the bound, and does to the right
    ju = np.asarray(c.paper_bound(DEG, n_steps=N_MAX, allow_stop=True).j_max)
    assert np.all(ju >= j - 1e-12)
    assert ju[54] > j[54]


def test_union_bound_monotone_in_n(paper):
    th = jnp.asarray(DIRS)
    ks = paper["regions"]
    js = []
    for n in range(N_MAX + 1):
        # K_0 u ... u K_n, padded with copies of K_0 (same shapes: one compilation)
        regs = jnp.concatenate([ks[: n + 1], jnp.broadcast_to(ks[:1], (N_MAX - n,) + ks.shape[1:])])
        js.append(np.asarray(c.max_push_bound_union(paper["xi_rel"], regs, paper["kappa"], th)))
    js = np.stack(js)
    assert np.all(np.diff(js, axis=0) >= -1e-12)
    for n in range(N_MAX + 1):  # at least the bound of each region in the union
        assert np.all(js[-1] >= bound(paper["xi_rel"], ks[n]) - 1e-12)


def test_gradients_finite():
    xi = jnp.array([0.0335, 0.0339])

    def total(b, hl, hw):
        foot = polygon.rectangle(hl, hw)
        k = c.capture_regions_raw(foot, LIM, -1.0, T1, TS, b, N_MAX)[-1]
        return jnp.sum(c.max_push_bound(xi, k, c.push_dcm_gain(b, 76.0, 0.1), jnp.asarray(DIRS)))

    vg = jax.jit(jax.value_and_grad(total, argnums=(0, 1, 2)))
    args = np.array([B, HL, HW])
    g = np.asarray(vg(*args)[1])
    assert np.all(np.isfinite(g)) and np.all(g != 0)
    h = 1e-6
    for i in range(3):  # central differences
        e = h * np.eye(3)[i]
        fd = (float(vg(*(args + e))[0]) - float(vg(*(args - e))[0])) / (2 * h)
        assert np.isclose(g[i], fd, rtol=1e-5)


def test_sweep_bound_compiled_per_setting_equals_the_eager_bound_and_keeps_its_gradient():
    """sweep_bound and sweep_bound_timing run as one program per setting (static scalars);
    the values are the eager computation's, and a traced setting (grad w.r.t. the mass)
    still differentiates through the eager path."""
    deg = np.arange(0.0, 360.0, 45.0)
    kw = dict(n_steps=3, mass=np.float64(60.0), t_ss=0.45, limits=d.StepLimits(0.25, 0.15, 0.18, 0.2))
    for fn, args in ((c.sweep_bound, ()), (c.sweep_bound_timing, (d.TimingLimits(),))):
        got = np.asarray(fn(deg, *args, **kw))
        want = np.asarray(fn.__wrapped__(deg, *args, **kw))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # the impulse bound scales as 1 / kappa, i.e. linearly in the mass
    g = jax.grad(lambda m: c.sweep_bound(deg, n_steps=3, mass=m)[0])(60.0)
    j = float(c.sweep_bound(deg, n_steps=3, mass=60.0)[0])
    np.testing.assert_allclose(float(g), j / 60.0, rtol=1e-9)
