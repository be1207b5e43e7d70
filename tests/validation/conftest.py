"""Shared validation fixtures."""

import pytest

LINK = ('<link name="{0}"><inertial><mass value="{1}"/><inertia ixx="{2}" ixy="0" ixz="0" '
        'iyy="{2}" iyz="0" izz="{2}"/></inertial></link>')
JOINT = ('<joint name="{0}" type="prismatic"><parent link="{1}"/><child link="{2}"/>'
         '<axis xyz="{3}"/><limit lower="-5" upper="5" effort="100" velocity="10"/></joint>')


@pytest.fixture(scope="session")
def point_mass_urdf(tmp_path_factory) -> str:
    """Path of a URDF: a unit point mass on x, y, z prismatic joints (joint space = R^3 with
    ``D = I``), the cheapest 3-D closed loop for field and export tests."""
    text = ('<robot name="point3"><link name="world"/>' + LINK.format("sx", 0, 0)
            + LINK.format("sy", 0, 0) + LINK.format("p", 1, 1e-3)
            + JOINT.format("x", "world", "sx", "1 0 0") + JOINT.format("y", "sx", "sy", "0 1 0")
            + JOINT.format("z", "sy", "p", "0 0 1") + "</robot>")
    path = tmp_path_factory.mktemp("robot") / "point3.urdf"
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="session")
def coarse_spatial_field():
    """Builder ``(kind, delta, delta_d) -> SpatialBandField`` of the 3-D test box
    (``kind = "box"``: ``Box((0.3, -0.2, 0.1), (0.6, 0.2, 0.3))``, ``rho = 0.1 delta``) or
    ellipsoid (``"ellipsoid"``: centre (0.4, 0, 0.3), semi-axes (0.15, 0.1, 0.08)) with coarse
    meshes and tables (seconds, not the shipped resolution); one build per arguments and
    process, shared by the test modules."""
    from vpf_sym.control import _spatial
    from vpf_sym.control.obstacles import Box, Ellipsoid

    built: dict = {}

    def build(kind: str, delta: float, delta_d: float):
        key = (kind, delta, delta_d)
        if key not in built:
            with pytest.MonkeyPatch.context() as mp:
                for name, value in (("MESH_H", 1.5), ("MESH_ARC", 1), ("TABLE_H", 0.5),
                                    ("CELLS", 6), ("NA", 10), ("NQ", 11), ("NQ2", 5)):
                    mp.setattr(_spatial, name, value)
                if kind == "box":
                    reg, rho = Box((0.3, -0.2, 0.1), (0.6, 0.2, 0.3)), 0.1 * delta
                else:
                    reg, rho = Ellipsoid((0.4, 0.0, 0.3), (0.15, 0.1, 0.08)), 0.0
                built[key] = _spatial.build_spatial_field(reg, delta, delta_d, rho)
        return built[key]

    return build


@pytest.fixture(scope="session")
def point_mass_box_scene(point_mass_urdf):
    """Generator function ``(start, target, lower, upper) -> yields (scenario, robot, controller)``:
    the point mass of :func:`point_mass_urdf` (PD kp 1, kd 2, gravity compensated, VPF, 30 s) and
    one box with a band 0.2 in its joint space. The BEM mesh is coarser than shipped
    (``_spatial.MESH_H = 1``: the closed loop is the point) until the generator is closed, so a
    module fixture uses it as ``yield from point_mass_box_scene(...)``."""

    def scene(start, target, lower, upper):
        from vpf_sym.control import _spatial, build_controller
        from vpf_sym.scenario.check import check_scenario
        from vpf_sym.scenario.load import scenario_from_dict

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(_spatial, "MESH_H", 1.0)
            sc = scenario_from_dict({
                "robot": point_mass_urdf, "space": "joint", "start": start, "target": target,
                "pd": {"kp": 1.0, "kd": 2.0, "gravity_compensation": True},
                "steering": {"mode": "vpf"},
                "obstacles": [{"shape": "box", "lower": lower, "upper": upper, "band": 0.2,
                               "name": "box"}],
                "sim": {"duration": 30.0},
            })
            robot = check_scenario(sc)
            yield sc, robot, build_controller(sc, robot)

    return scene


@pytest.fixture(scope="session")
def ray_points():
    """``ray_points(region, qs, rng, rho=0.0) -> (m, N)``: points at the levels ``qs (m,)`` of
    ``region.signed_distance - rho`` on random rays from the centre of a box or ellipsoid
    (bisection on each ray, to rounding)."""
    import numpy as np

    def draw(region, qs, rng, rho: float = 0.0):
        qs = np.asarray(qs, dtype=float)
        c = (np.asarray(region.center) if hasattr(region, "center") else
             0.5 * (np.asarray(region.lower) + np.asarray(region.upper)))
        d = rng.normal(size=(len(qs), region.dim))
        d /= np.linalg.norm(d, axis=1)[:, None]
        lo, hi = np.zeros(len(qs)), np.full(len(qs), 10.0)
        for _ in range(70):
            mid = 0.5 * (lo + hi)
            above = region.signed_distance(c + mid[:, None] * d) - rho > qs
            hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
        return c + (0.5 * (lo + hi))[:, None] * d

    return draw


@pytest.fixture(scope="session")
def fd_laplacian():
    """``fd_laplacian(fn, x, h, scale) -> (m,)``: the 2N+1-point finite-difference Laplacian of
    ``fn`` (points (m, N) -> (m,)) at ``x`` with step ``h``, divided by ``scale`` (signed)."""
    import numpy as np

    def lap(fn, x, h: float, scale: float = 1.0):
        dim = x.shape[1]
        tot = -2 * dim * fn(x)
        for k in range(dim):
            dx = np.zeros(dim)
            dx[k] = h
            tot = tot + fn(x + dx) + fn(x - dx)
        return tot / h**2 / scale

    return lap
