"""The simulated objects' spectral library: 16 fruit varieties, each real and fake (32
materials), plus the two calibration targets.

Every curve is a closed-form, deterministic function of wavelength, built from the physics
the gripper paper relies on:

* real fruit: pigment absorption in the visible (UV-absorbing flavonoids below ~400 nm,
  chlorophyll at ~675 nm and ~430 nm, anthocyanins at ~540 nm, carotenoids at ~420-500 nm,
  brown tannins falling with wavelength), a red edge where the pigments stop absorbing, a high NIR scattering plateau
  (0.47-0.82), liquid-water bands near 755 nm and 840 nm (weak) and 975 nm (a clear dip),
  and the wing of the strong 1200 nm water band, so reflectance falls beyond ~1100 nm;
* its fake twin (painted plastic or polystyrene): the same visible curve within ~2 %
  (the paint matches the colour), but its own NIR: no water bands, a different and flatter
  plateau, and weak C-H overtone dips near 912, 1020 and 1190 nm.

Reflectance model, with absorbance ``A`` (natural log units) and scattering base ``B``::

    real(l) = B(l) * exp(-A_pig(l) - A_water(l))
    fake(l) = exp(-A_pig(l)) * (B(l) * (1 - s(l)) + F(l) * s(l)) * (1 + tint)

where ``s`` is a smooth step at 735 nm and ``F`` the plastic's NIR plateau with its C-H dips.

Nothing here imports Qt, pyqtgraph or ``spectrogui.core``.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Texture",
    "Material",
    "CalibrationTarget",
    "VARIETIES",
    "MATERIALS",
    "WHITE_TILE",
    "DARK_CAP",
    "CALIBRATION_TARGETS",
    "material_ids",
    "get_target",
    "varied_reflectance",
]


def _band(wl: np.ndarray, centre_nm: float, sigma_nm: float) -> np.ndarray:
    """Unit-height Gaussian band on ``wl`` (nm), same shape as ``wl``."""
    return np.exp(-0.5 * ((wl - centre_nm) / sigma_nm) ** 2)


def _step(wl: np.ndarray, edge_nm: float, width_nm: float) -> np.ndarray:
    """Logistic step from 0 (short wavelengths) to 1 (long), same shape as ``wl``."""
    return 1.0 / (1.0 + np.exp(-(wl - edge_nm) / width_nm))


def _stable_seed(text: str) -> int:
    """A seed that depends only on ``text`` (not on Python's per-process hash salt)."""
    return zlib.crc32(text.encode("utf-8"))


# ----------------------------------------------------------------------------- textures
@dataclass(frozen=True)
class Texture:
    """How the endoscope sees a surface up close (procedural, see ``camera.py``).

    ``grain_px``: size of the coarse mottling in pixels (at 640x480). ``roughness``: contrast
    of the surface relief, 0..1. ``gloss``: strength of the specular highlight, 0..1.
    ``spot_density``: spots (lenticels, seeds, pores) per 10,000 pixels; ``spot_rgb`` their
    colour and ``spot_px`` their radius in pixels. ``fuzz``: fine hair streaks, 0..1 (kiwi,
    peach). ``seed``: makes the pattern of one material reproducible.
    """

    grain_px: float
    roughness: float
    gloss: float
    spot_density: float
    spot_rgb: tuple[int, int, int]
    spot_px: float
    fuzz: float
    seed: int


# ----------------------------------------------------------------------------- varieties
@dataclass(frozen=True)
class _Variety:
    """Parameters of one fruit variety (absorbances are in natural-log units)."""

    name: str
    width_mm: float  # diameter across the fingers
    rgb: tuple[int, int, int]  # camera colour of the skin
    chl: float  # chlorophyll absorbance at 675 nm
    anth: float  # anthocyanin absorbance at 540 nm
    car: float  # carotenoid absorbance at ~460 nm
    brown: float  # brown tannin absorbance at 400 nm (falls with wavelength)
    plateau: float  # real fruit NIR scattering plateau (reflectance near 850 nm)
    slope: float  # fractional change of the plateau per 300 nm
    water: float  # water-band strength (1 = typical fruit)
    fake_plateau: float  # the fake twin's NIR plateau
    fake_slope: float  # the fake twin's fractional plateau change per 300 nm
    ch: float  # depth of the fake's C-H overtone dips (absorbance)
    tint: float  # fake's overall visible offset, fraction (a few %)
    grain_px: float
    roughness: float
    spot_density: float
    spot_rgb: tuple[int, int, int]
    spot_px: float
    fuzz: float


#: The 16 varieties. The paper names 15; "lime" is our choice for the 16th.
VARIETIES: tuple[_Variety, ...] = (
    _Variety(
        "kiwi",
        55,
        (122, 94, 56),
        chl=0.55,
        anth=0.0,
        car=0.35,
        brown=1.7,
        plateau=0.63,
        slope=-0.06,
        water=1.0,
        fake_plateau=0.45,
        fake_slope=0.02,
        ch=0.05,
        tint=0.015,
        grain_px=10,
        roughness=0.55,
        spot_density=1.5,
        spot_rgb=(80, 60, 35),
        spot_px=1.5,
        fuzz=0.9,
    ),
    _Variety(
        "banana",
        36,
        (229, 200, 62),
        chl=0.12,
        anth=0.0,
        car=1.9,
        brown=0.25,
        plateau=0.78,
        slope=-0.10,
        water=0.8,
        fake_plateau=0.55,
        fake_slope=0.00,
        ch=0.06,
        tint=-0.015,
        grain_px=40,
        roughness=0.18,
        spot_density=0.6,
        spot_rgb=(90, 65, 30),
        spot_px=2.5,
        fuzz=0.0,
    ),
    _Variety(
        "green grape",
        20,
        (163, 190, 92),
        chl=1.0,
        anth=0.0,
        car=0.45,
        brown=0.05,
        plateau=0.55,
        slope=-0.12,
        water=1.35,
        fake_plateau=0.72,
        fake_slope=-0.02,
        ch=0.07,
        tint=0.02,
        grain_px=30,
        roughness=0.12,
        spot_density=0.1,
        spot_rgb=(200, 210, 150),
        spot_px=1.5,
        fuzz=0.0,
    ),
    _Variety(
        "lemon",
        60,
        (244, 221, 52),
        chl=0.08,
        anth=0.0,
        car=1.6,
        brown=0.05,
        plateau=0.81,
        slope=-0.05,
        water=0.9,
        fake_plateau=0.66,
        fake_slope=0.03,
        ch=0.05,
        tint=-0.02,
        grain_px=7,
        roughness=0.45,
        spot_density=6.0,
        spot_rgb=(220, 190, 40),
        spot_px=2.0,
        fuzz=0.0,
    ),
    _Variety(
        "mango",
        70,
        (238, 168, 52),
        chl=0.22,
        anth=0.35,
        car=2.3,
        brown=0.1,
        plateau=0.72,
        slope=-0.08,
        water=1.05,
        fake_plateau=0.88,
        fake_slope=-0.03,
        ch=0.06,
        tint=0.015,
        grain_px=45,
        roughness=0.15,
        spot_density=0.8,
        spot_rgb=(200, 150, 60),
        spot_px=1.2,
        fuzz=0.0,
    ),
    _Variety(
        "avocado",
        65,
        (48, 70, 30),
        chl=2.3,
        anth=0.0,
        car=0.5,
        brown=0.85,
        plateau=0.58,
        slope=-0.04,
        water=1.15,
        fake_plateau=0.41,
        fake_slope=0.04,
        ch=0.08,
        tint=-0.015,
        grain_px=6,
        roughness=0.85,
        spot_density=3.0,
        spot_rgb=(70, 90, 40),
        spot_px=2.0,
        fuzz=0.0,
    ),
    _Variety(
        "plum",
        50,
        (92, 32, 72),
        chl=0.2,
        anth=2.6,
        car=0.3,
        brown=0.4,
        plateau=0.61,
        slope=-0.09,
        water=1.2,
        fake_plateau=0.79,
        fake_slope=0.01,
        ch=0.05,
        tint=0.02,
        grain_px=50,
        roughness=0.10,
        spot_density=0.4,
        spot_rgb=(150, 120, 150),
        spot_px=1.5,
        fuzz=0.0,
    ),
    _Variety(
        "orange",
        75,
        (245, 140, 30),
        chl=0.05,
        anth=0.1,
        car=2.9,
        brown=0.1,
        plateau=0.76,
        slope=-0.06,
        water=1.0,
        fake_plateau=0.57,
        fake_slope=0.05,
        ch=0.07,
        tint=-0.02,
        grain_px=6,
        roughness=0.55,
        spot_density=8.0,
        spot_rgb=(220, 120, 20),
        spot_px=2.2,
        fuzz=0.0,
    ),
    _Variety(
        "red apple",
        75,
        (190, 32, 36),
        chl=0.3,
        anth=2.0,
        car=0.55,
        brown=0.15,
        plateau=0.82,
        slope=-0.07,
        water=1.0,
        fake_plateau=0.66,
        fake_slope=-0.01,
        ch=0.06,
        tint=0.015,
        grain_px=35,
        roughness=0.2,
        spot_density=1.2,
        spot_rgb=(220, 190, 120),
        spot_px=1.3,
        fuzz=0.0,
    ),
    _Variety(
        "pear",
        65,
        (190, 198, 92),
        chl=0.7,
        anth=0.0,
        car=0.85,
        brown=0.35,
        plateau=0.70,
        slope=-0.05,
        water=0.95,
        fake_plateau=0.53,
        fake_slope=0.02,
        ch=0.05,
        tint=-0.015,
        grain_px=12,
        roughness=0.4,
        spot_density=4.0,
        spot_rgb=(140, 120, 60),
        spot_px=1.6,
        fuzz=0.0,
    ),
    _Variety(
        "strawberry",
        30,
        (208, 30, 40),
        chl=0.1,
        anth=2.4,
        car=0.2,
        brown=0.1,
        plateau=0.47,
        slope=-0.14,
        water=1.45,
        fake_plateau=0.69,
        fake_slope=0.00,
        ch=0.07,
        tint=0.02,
        grain_px=14,
        roughness=0.5,
        spot_density=5.0,
        spot_rgb=(235, 205, 90),
        spot_px=2.6,
        fuzz=0.0,
    ),
    _Variety(
        "red grape",
        19,
        (142, 40, 62),
        chl=0.4,
        anth=1.8,
        car=0.2,
        brown=0.2,
        plateau=0.56,
        slope=-0.11,
        water=1.3,
        fake_plateau=0.38,
        fake_slope=0.03,
        ch=0.06,
        tint=-0.02,
        grain_px=30,
        roughness=0.12,
        spot_density=0.2,
        spot_rgb=(180, 140, 160),
        spot_px=1.5,
        fuzz=0.0,
    ),
    _Variety(
        "black grape",
        21,
        (46, 26, 46),
        chl=0.15,
        anth=3.2,
        car=0.1,
        brown=1.0,
        plateau=0.48,
        slope=-0.10,
        water=1.3,
        fake_plateau=0.64,
        fake_slope=-0.02,
        ch=0.08,
        tint=0.015,
        grain_px=30,
        roughness=0.1,
        spot_density=0.3,
        spot_rgb=(110, 100, 120),
        spot_px=1.5,
        fuzz=0.0,
    ),
    _Variety(
        "green apple",
        72,
        (142, 200, 80),
        chl=1.25,
        anth=0.0,
        car=0.6,
        brown=0.05,
        plateau=0.80,
        slope=-0.06,
        water=1.0,
        fake_plateau=0.95,
        fake_slope=-0.02,
        ch=0.06,
        tint=-0.015,
        grain_px=35,
        roughness=0.2,
        spot_density=1.5,
        spot_rgb=(210, 225, 170),
        spot_px=1.3,
        fuzz=0.0,
    ),
    _Variety(
        "peach",
        65,
        (240, 160, 110),
        chl=0.15,
        anth=0.8,
        car=1.2,
        brown=0.25,
        plateau=0.68,
        slope=-0.08,
        water=1.1,
        fake_plateau=0.50,
        fake_slope=0.04,
        ch=0.05,
        tint=0.02,
        grain_px=25,
        roughness=0.3,
        spot_density=0.5,
        spot_rgb=(200, 90, 60),
        spot_px=3.0,
        fuzz=0.7,
    ),
    # Our choice for the 16th variety (the paper lists only 15).
    _Variety(
        "lime",
        50,
        (98, 168, 48),
        chl=1.8,
        anth=0.0,
        car=0.3,
        brown=0.1,
        plateau=0.66,
        slope=-0.05,
        water=1.05,
        fake_plateau=0.84,
        fake_slope=0.00,
        ch=0.07,
        tint=-0.02,
        grain_px=6,
        roughness=0.5,
        spot_density=7.0,
        spot_rgb=(80, 150, 40),
        spot_px=2.0,
        fuzz=0.0,
    ),
)


def _pigment_absorbance(v: _Variety, wl: np.ndarray) -> np.ndarray:
    """Absorbance (ln units) of the skin pigments and cuticle, shape of ``wl`` (nm)."""
    cuticle = 0.12 + 2.2 * np.exp(-(wl - 345.0) / 38.0) + 1.0 * _band(wl, 378.0, 22.0)
    chlorophyll = (
        _band(wl, 675.0, 15.0)
        + 0.55 * _band(wl, 432.0, 22.0)
        + 0.18 * _band(wl, 620.0, 18.0)
        + 0.3 * _band(wl, 565.0, 60.0)
    )
    anthocyanin = _band(wl, 540.0, 38.0) + 0.25 * _band(wl, 590.0, 25.0)
    carotenoid = (
        0.85 * _band(wl, 452.0, 20.0) + _band(wl, 482.0, 17.0) + 0.55 * _band(wl, 425.0, 15.0)
    )
    tannin = np.exp(-(wl - 400.0) / 110.0)
    return (
        cuticle + v.chl * chlorophyll + v.anth * anthocyanin + v.car * carotenoid + v.brown * tannin
    )


def _water_absorbance(v: _Variety, wl: np.ndarray) -> np.ndarray:
    """Absorbance (ln units) of the fruit's water, shape of ``wl`` (nm)."""
    bands = (
        0.025 * _band(wl, 755.0, 12.0)
        + 0.03 * _band(wl, 840.0, 20.0)
        + 0.13 * _band(wl, 975.0, 28.0)
        + 0.55 * _band(wl, 1200.0, 55.0)
    )
    return v.water * bands


def _scattering_base(v: _Variety, wl: np.ndarray) -> np.ndarray:
    """Real fruit's scattering level B(l) (reflectance without absorbers), shape of ``wl``;
    the slope (water continuum, cell structure) acts in the NIR only."""
    return v.plateau * (1.0 + v.slope * (np.maximum(wl, 750.0) - 850.0) / 300.0)


def _plastic_nir(v: _Variety, wl: np.ndarray) -> np.ndarray:
    """The fake's NIR plateau F(l) with weak C-H overtone dips, shape of ``wl`` (nm)."""
    ch = _band(wl, 912.0, 10.0) + 0.8 * _band(wl, 1020.0, 14.0) + 1.5 * _band(wl, 1190.0, 20.0)
    return v.fake_plateau * (1.0 + v.fake_slope * (wl - 900.0) / 300.0) * np.exp(-v.ch * ch)


def _real_reflectance(v: _Variety, wl: np.ndarray) -> np.ndarray:
    return _scattering_base(v, wl) * np.exp(-_pigment_absorbance(v, wl) - _water_absorbance(v, wl))


def _fake_reflectance(v: _Variety, wl: np.ndarray) -> np.ndarray:
    s = _step(wl, 735.0, 14.0)
    base = _scattering_base(v, wl) * (1.0 - s) + _plastic_nir(v, wl) * s
    return np.exp(-_pigment_absorbance(v, wl)) * base * (1.0 + v.tint)


# ----------------------------------------------------------------------------- materials
@dataclass(frozen=True)
class Material:
    """One simulated object on the table: a real fruit or its fake twin.

    ``id`` is ``"<variety>/real"`` or ``"<variety>/fake"`` (e.g. ``"kiwi/fake"``);
    ``display_name`` is for people (``"Kiwi (fake)"``). ``width_mm`` is the diameter across
    the fingers (where the gripper makes contact), ``rgb`` the skin colour the cameras draw
    (0-255 each), ``texture`` how the endoscope sees it up close.
    """

    id: str
    variety: str
    is_real: bool
    display_name: str
    width_mm: float
    rgb: tuple[int, int, int]
    texture: Texture
    _params: _Variety = field(repr=False, compare=False)

    #: Fruit sits on the table; calibration targets are held at the probe.
    held_at_probe = False
    #: Whether the object lets ambient light reach the probe (it shadows some of it).
    blocks_ambient = False

    def reflectance(self, wavelengths_nm) -> np.ndarray:
        """Diffuse reflectance in [0, 1] at ``wavelengths_nm`` (any shape, nm), same shape."""
        wl = np.asarray(wavelengths_nm, dtype=np.float64)
        if self.is_real:
            r = _real_reflectance(self._params, wl)
        else:
            r = _fake_reflectance(self._params, wl)
        return np.clip(r, 0.0, 1.0)


@dataclass(frozen=True)
class CalibrationTarget:
    """A calibration reference the technician holds against the probe.

    ``"white_tile"`` (Spectralon-like, ~0.99) and ``"dark_cap"`` (probe covered: nothing
    reaches the fibre). Both are held at the probe regardless of the arm's pose and block
    the ambient light. ``width_mm`` is 0: the fingers never touch them.
    """

    id: str
    display_name: str
    rgb: tuple[int, int, int]
    texture: Texture
    width_mm: float = 0.0
    variety: str = ""
    is_real: bool = False
    held_at_probe = True
    blocks_ambient = True

    def reflectance(self, wavelengths_nm) -> np.ndarray:
        """Reflectance in [0, 1] at ``wavelengths_nm`` (any shape, nm), same shape."""
        wl = np.asarray(wavelengths_nm, dtype=np.float64)
        if self.id == "dark_cap":
            return np.zeros_like(wl)
        # Spectralon: ~0.99 flat, a little lower towards the UV and beyond 1100 nm.
        r = 0.99 - 0.05 * np.exp(-(wl - 338.0) / 30.0) - 0.012 * _step(wl, 1130.0, 25.0)
        return np.clip(r, 0.0, 1.0)


def _texture_for(v: _Variety, real: bool) -> Texture:
    """Real skins are rougher; fakes are smoother, glossier and have fainter details."""
    seed = _stable_seed(f"{v.name}/{'real' if real else 'fake'}")
    if real:
        return Texture(
            v.grain_px, v.roughness, 0.12, v.spot_density, v.spot_rgb, v.spot_px, v.fuzz, seed
        )
    return Texture(
        v.grain_px * 1.6,
        v.roughness * 0.35,
        0.75,
        v.spot_density * 0.4,
        v.spot_rgb,
        v.spot_px,
        v.fuzz * 0.15,
        seed,
    )


def _build_materials() -> tuple[Material, ...]:
    out = []
    for v in VARIETIES:
        for real in (True, False):
            kind = "real" if real else "fake"
            out.append(
                Material(
                    id=f"{v.name}/{kind}",
                    variety=v.name,
                    is_real=real,
                    display_name=f"{v.name.capitalize()} ({kind})",
                    width_mm=float(v.width_mm),
                    rgb=v.rgb,
                    texture=_texture_for(v, real),
                    _params=v,
                )
            )
    return tuple(out)


#: The 32 materials, in taxonomy order (variety by variety, real before fake).
MATERIALS: tuple[Material, ...] = _build_materials()

_FLAT = Texture(200.0, 0.02, 0.0, 0.0, (0, 0, 0), 1.0, 0.0, 1)
WHITE_TILE = CalibrationTarget("white_tile", "White reference tile", (250, 250, 250), _FLAT)
DARK_CAP = CalibrationTarget("dark_cap", "Dark cap (probe covered)", (10, 10, 10), _FLAT)
CALIBRATION_TARGETS: tuple[CalibrationTarget, ...] = (WHITE_TILE, DARK_CAP)

_BY_ID = {m.id: m for m in MATERIALS} | {t.id: t for t in CALIBRATION_TARGETS}


def material_ids() -> list[str]:
    """The 32 material ids, in taxonomy order (``"kiwi/real"``, ``"kiwi/fake"``, ...)."""
    return [m.id for m in MATERIALS]


def get_target(target_id: str) -> Material | CalibrationTarget:
    """The material or calibration target with this id; ``KeyError`` naming the choices."""
    try:
        return _BY_ID[target_id]
    except KeyError:
        raise KeyError(
            f"unknown target {target_id!r}: use a material id like 'kiwi/real' or "
            f"'kiwi/fake', 'white_tile' or 'dark_cap'"
        ) from None


# ----------------------------------------------------------------------------- variability
def _paint_absorbance(v: _Variety, wl: np.ndarray) -> np.ndarray:
    """Absorbance (ln units) of the paint on a fake: the same colour as the fruit's pigments
    but from paint pigments - a broad phthalo-like band near 640 nm instead of chlorophyll's
    sharp 675/432 nm pair, a quinacridone-like band at 555 nm instead of anthocyanin, an azo
    yellow edge instead of carotenoid's triple band, iron-oxide brown - on a white base
    (titanium dioxide absorbs below ~400 nm)."""
    base = 0.1 + 2.5 * _step(-wl, -395.0, 8.0)
    green = _band(wl, 640.0, 45.0) + 0.35 * _band(wl, 430.0, 35.0)
    red = _band(wl, 555.0, 45.0)
    yellow = _step(-wl, -495.0, 18.0)
    brown = np.exp(-(wl - 400.0) / 140.0)
    return base + v.chl * green + v.anth * red + 0.9 * v.car * yellow + v.brown * brown


def varied_reflectance(
    material,
    wavelengths_nm,
    factors: dict[str, float],
    *,
    paint: bool = False,
) -> np.ndarray:
    """Reflectance of one *instance* of ``material``: its variety's parameters scaled by
    ``factors`` (multipliers, 1 = the library curve): ``"pigments"`` (every pigment
    absorbance), ``"water"`` (water bands), ``"plateau"`` (real and fake NIR plateaus) and
    ``"gloss"`` (a flat specular reflectance added, 0..1). ``paint=True`` colours fakes with
    paint pigments (:func:`_paint_absorbance`) instead of the fruit's own. Shape of
    ``wavelengths_nm``; calibration targets are returned unchanged."""
    from dataclasses import replace

    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    if not isinstance(material, Material):
        return material.reflectance(wl)
    v = material._params
    f = {"pigments": 1.0, "water": 1.0, "plateau": 1.0, "gloss": 0.0, **factors}
    pig = float(f["pigments"])
    v = replace(
        v,
        chl=v.chl * pig,
        anth=v.anth * pig,
        car=v.car * pig,
        brown=v.brown * pig,
        water=v.water * float(f["water"]),
        plateau=v.plateau * float(f["plateau"]),
        fake_plateau=v.fake_plateau * float(f["plateau"]),
    )
    if material.is_real:
        r = _real_reflectance(v, wl)
    elif paint:
        s = _step(wl, 735.0, 14.0)
        base = _scattering_base(v, wl) * (1.0 - s) + _plastic_nir(v, wl) * s
        r = np.exp(-_paint_absorbance(v, wl)) * base * (1.0 + v.tint)
    else:
        r = _fake_reflectance(v, wl)
    return np.clip(r + float(f["gloss"]), 0.0, 1.0)
