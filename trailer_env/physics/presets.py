"""Named parameter sets from the thesis, with the source of every number.

``thesis-mack``       Mack CXN 603 tractor + 53 ft trailer (thesis Table A-1 and the Appendix B
                      m-file; the trailer yaw inertia appears only in the m-file).
``thesis-car-check``  the Appendix B passenger car with a negligible trailer, as the thesis used to
                      verify its equations (m2 = 0, I2 = 1e-7, d = e = h = 1e-4, C_t = 0).
``thesis-scale-1-14`` the 1/14 scale Tamiya tractor and the scale trailer of Appendix D, with
                      yaw inertias from the pendulum trials and cornering stiffnesses by similitude.

The thesis gives cornering stiffnesses as negative numbers (``cf = -100000``); here they are
positive (``C = -c``), see :mod:`trailer_env.physics.params`.
"""

from __future__ import annotations

from trailer_env.physics.inertia import scale_tractor_inertia, scale_trailer_inertia
from trailer_env.physics.params import VehicleParams

INCH = 0.0254  # [m]
FOOT = 0.3048  # [m]

THESIS_MACK = VehicleParams(
    name="thesis-mack",
    m1=6417.0,  # Table A-1 / m-file
    I1=27521.79,  # Table A-1 / m-file (printed "kg m^4": kg m^2)
    a=4.217,  # Table A-1 / m-file
    b=3.3765,  # Table A-1 / m-file
    d=3.3765,  # Table A-1 / m-file (fifth wheel over the drive axle)
    C_f=100000.0,  # m-file cf = -100000 N/rad
    C_r=300000.0,  # m-file cr = -300000 N/rad
    m2=41846.0,  # Table A-1 / m-file
    I2=932923.79,  # m-file only (Table A-1 leaves it blank); = m2 (L^2 + W^2) / 12, L = 2e, W = 102 in
    e=8.075,  # Table A-1 / m-file
    h=2.93,  # Table A-1 / m-file
    C_t=300000.0,  # m-file ct = -300000 N/rad
    track_width=2.41,  # Table A-1
    # Drawing only: Table A-1's l = 6.75 m is shorter than its own wheelbase a + b = 7.59 m, so
    # the drawn tractor is the wheelbase plus 1.2 m front and 0.6 m rear overhang.
    tractor_length=4.217 + 3.3765 + 1.8,
    trailer_length=2 * 8.075,  # 53 ft nominal; the thesis's e = 8.075 m is half of 16.15 m
    trailer_width=102 * INCH,  # Ch. 4: "a fifty three foot long trailer that is 102 inches wide"
)

THESIS_CAR_CHECK = VehicleParams(
    name="thesis-car-check",
    m1=1031.92,  # Appendix B, car parameters
    I1=1850.5,
    a=0.9271,
    b=1.5621,
    d=0.0001,
    C_f=77500.0,  # cf = -77500
    C_r=116250.0,  # cr = -116250
    m2=0.0,
    I2=1e-7,
    e=0.0001,
    h=0.0001,
    C_t=0.0,
    track_width=1.5,  # drawing only (not in the thesis)
    tractor_length=4.3,  # drawing only
    trailer_length=0.0002,
    trailer_width=0.0002,
)


def _similitude_stiffness(full: VehicleParams, fz_scale: tuple[float, float, float]):
    """Scale cornering stiffness keeping each axle's cornering coefficient C / F_z of ``full``.

    With Froude speed scaling (U^2 / (g L) equal) this keeps the dimensionless group
    C L / (m U^2) = (C / F_z)(F_z / (m g))(g L / U^2) of every axle equal to full scale.
    """
    fz_full = full.axle_loads
    stiff_full = (full.C_f, full.C_r, full.C_t)
    return tuple(c / fz * fzs for c, fz, fzs in zip(stiff_full, fz_full, fz_scale, strict=True))


def _thesis_scale() -> VehicleParams:
    base = VehicleParams(
        name="thesis-scale-1-14",
        m1=3.080,  # Table D-4
        I1=scale_tractor_inertia().inertia,  # Eq. 5.1 on Table D-2 (thesis: 0.129)
        a=0.217,  # Table D-4
        b=0.257,  # Table D-4
        d=0.257,  # Table D-4
        C_f=1.0,  # placeholder, replaced below by similitude
        C_r=1.0,
        m2=5.21,  # Table D-7 (chassis 1.39 + container 3.82)
        I2=scale_trailer_inertia().inertia,  # Eq. 5.1 on Table D-5 (thesis: 0.98)
        e=0.50,  # Table D-7
        h=0.39,  # Table D-7
        C_t=1.0,
        track_width=0.17,  # Table D-7 (trailer track width)
        tractor_length=(0.217 + 0.257) + 1.8 / 14,  # drawing only, as the full-scale preset
        trailer_length=53 * FOOT / 14,  # 1/14 of the 53 ft container
        trailer_width=102 * INCH / 14,
    )
    c_f, c_r, c_t = _similitude_stiffness(THESIS_MACK, base.axle_loads)
    return base.replace(C_f=c_f, C_r=c_r, C_t=c_t)


THESIS_SCALE_1_14 = _thesis_scale()

PRESETS: dict[str, VehicleParams] = {p.name: p for p in (THESIS_MACK, THESIS_CAR_CHECK, THESIS_SCALE_1_14)}


def get_preset(name: str) -> VehicleParams:
    """The preset called ``name``: a thesis preset, or a truck of
    :mod:`trailer_env.physics.truck` at its nominal load; a :class:`KeyError` lists the names."""
    if name in PRESETS:
        return PRESETS[name]
    from trailer_env.physics import truck

    if name in truck.TRUCKS:
        return truck.nominal(truck.TRUCKS[name])
    known = ", ".join([*PRESETS, *truck.TRUCKS])
    raise KeyError(f"unknown preset {name!r}; known presets: {known}")
