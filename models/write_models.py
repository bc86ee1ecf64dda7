"""Write the GEMINI model files and the settings they start with.

``python -m models.write_models`` writes, from the world's channel map
(:meth:`sim_hw.world.World.channel_map`) and the matrices of
:mod:`models.geometry_matrices`:

- ``models/gemini_p1_et.yaml`` (``x1isip1``): platform 1, ET mode, the six
  isolation loops, and the MIMO tilt subtraction from the tiltmeter into the
  T360 X channel (engaged by ramping ``X1:ISI-P1_TILT2X_GAIN`` to 1);
- ``models/gemini_p2_et.yaml`` (``x1isip2``): platform 2, ET mode, with the
  SPI loops (X, Y and pitch: :data:`models.controllers.SPI_DOFS`) in
  parallel with its isolation loops, and all six SPI channels calibrated
  and recorded;
- ``models/gemini_p1_lgwa.yaml`` (``x1isip1lgwa``): platform 1, LGWA mode,
  the single high-gain X loop, recording the three science sensors;

and beside each one ``models/snap/<model>_safe.snap``: the filter-module
switch settings that engage the designed FMs (SDF's ``safe.snap``, which
the daemon restores at start). The DAC watchdog (DACKILL) starts tripped,
as the RCG's does: reset it (``X1:ISI-P1_WD_RESET``) to close the loops.

Signal path, per platform (channel names ``X1:ISI-<part>``)::

    ADC0 -> P1_T360_<n>_<axis> (counts -> m) -> P1_T3602CART -> P1_BLND_<DOF>_T360 (H) -+
    ADC0 -> P1_COBRI2CART (counts -> m) ---------------------> P1_BLND_<DOF>_COBRI (L) -+-> P1_BLND_<DOF>
    P1_BLND_<DOF> -> P1_ISO_<DOF> (N) [+ P2_SPI_<DOF> on platform 2] -> P1_CART2ACT (counts) -> P1_WD -> DAC0
    ADC0 -> P2_SPICAL (counts -> m, rad; P2 - P1) -> P2_SPI_<DOF> (N) -> P2_DRV_<DOF>
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml
from filters import foton
from filters.records import FM_REQUEST, STARTUP_REQUEST
from rts import snap
from sim_hw.world import World

from models.controllers import SPI_DOFS
from models.geometry_matrices import DOFS
from models.inputs import BudgetInputs
from models.write_foton import FOTON_DIR

MODELS_DIR = Path(__file__).resolve().parent
SNAP_DIR = MODELS_DIR / "snap"

#: file stem -> (model name, platform, mode, dcuid, foton file)
MODEL_FILES = {
    "gemini_p1_et": ("x1isip1", "P1", "et", 21, "X1ISIP1"),
    "gemini_p2_et": ("x1isip2", "P2", "et", 22, "X1ISIP2"),
    "gemini_p1_lgwa": ("x1isip1lgwa", "P1", "lgwa", 23, "X1ISIP1LGWA"),
}
IFO, SYS = "X1", "ISI"
#: DACKILL trips above this fraction of the DAC's full scale
WATCHDOG_FRACTION = 0.9


def _r(x: float) -> float:
    """Matrix elements to 12 significant digits: readable, and exact to the geometry's precision."""
    return float(f"{x:.12g}")


def _matrix(m) -> list[list[float]]:
    """Rows of ``_r`` elements; an element below 1e-12 of the matrix's largest is rounding, written as 0.

    (An inverted geometry has such leftovers in place of zeros, and which ones a machine's
    LAPACK leaves differs: the file would not regenerate the same elsewhere.)
    """
    m = np.atleast_2d(np.asarray(m, dtype=float))
    tiny = 1e-12 * np.abs(m).max(initial=0.0)
    return [[_r(v) if abs(v) >= tiny else 0.0 for v in row] for row in m]


def _spi_sign(channel: dict, platform: str) -> float:
    """+1 if the SPI channel measures ``platform`` minus the other platform, -1 if the reverse."""
    a, b = (t.strip().split("_")[0] for t in channel["measures"].split(" - "))
    if a == platform:
        return 1.0
    if b == platform:
        return -1.0
    raise ValueError(f"SPI channel {channel['name']} measures {channel['measures']!r}: expected {platform} in it")


def model_document(name: str, inputs: BudgetInputs, world: World) -> dict:
    """The model file of ``name`` (a key of :data:`MODEL_FILES`) as a YAML-ready dict."""
    model, pl, mode, dcuid, fotonfile = MODEL_FILES[name]
    p = inputs.p
    cm = world.channel_map(pl)
    adc = {ch["name"]: ch for ch in cm["adc"]}
    geo = inputs.matrices.geometry
    parts: dict[str, dict] = {"ADC0": {"type": "adc", "card": 0}}

    # T360: per-channel calibration, then the sensing matrix
    t360 = []
    for ch_name in geo.t360_names:
        ch = adc[ch_name]
        part = f"{pl}_{ch_name}"
        parts[part] = {"type": "filter", "input": f"ADC0.{ch['channel']}"}
        t360.append(part)
    parts[f"{pl}_T3602CART"] = {"type": "matrix", "inputs": t360, "values": _matrix(inputs.matrices.t360)}

    # COBRI: counts -> m in the sensing matrix
    cobri = [adc[n] for n in geo.cobri_names]
    cal = np.diag([1.0 / c["counts_per_unit"] for c in cobri])
    parts[f"{pl}_COBRI2CART"] = {"type": "matrix", "inputs": [f"ADC0.{c['channel']}" for c in cobri],
                                 "values": _matrix(inputs.matrices.cobri @ cal)}

    dofs = DOFS if mode == "et" else ("X",)
    t360_x = f"{pl}_T3602CART.1"
    if mode == "et" and pl == "P1":
        tilt = [adc["TILT_RX"], adc["TILT_RY"]]
        parts[f"{pl}_TILTCAL"] = {"type": "matrix", "inputs": [f"ADC0.{c['channel']}" for c in tilt],
                                  "values": _matrix(np.diag([1.0 / c["counts_per_unit"] for c in tilt]))}
        parts[f"{pl}_TILT2X"] = {"type": "filter", "input": f"{pl}_TILTCAL.2"}
        parts[f"{pl}_T360_X_TILTCORR"] = {"type": "sum", "inputs": [t360_x, f"{pl}_TILT2X"]}
        t360_x = f"{pl}_T360_X_TILTCORR"
    drive = []
    for k, dof in enumerate(DOFS, start=1):
        if dof not in dofs:
            continue
        hi, lo = f"{pl}_BLND_{dof}_T360", f"{pl}_BLND_{dof}_COBRI"
        parts[hi] = {"type": "filter", "input": t360_x if dof == "X" else f"{pl}_T3602CART.{k}"}
        parts[lo] = {"type": "filter", "input": f"{pl}_COBRI2CART.{k}"}
        parts[f"{pl}_BLND_{dof}"] = {"type": "sum", "inputs": [hi, lo]}
        parts[f"{pl}_ISO_{dof}"] = {"type": "filter", "input": f"{pl}_BLND_{dof}"}
        drive.append(f"{pl}_ISO_{dof}")
    if mode == "et" and pl == p.spi.platform:
        # every SPI channel calibrated (output k is DOF k), so that the DOFs
        # without a loop are witnessed too; this platform minus the other (the
        # paper's U_SPI = X2 - X1)
        spi = [adc[f"SPI_{dof}"] for dof in DOFS]
        sign = [_spi_sign(c, pl) for c in spi]
        parts[f"{pl}_SPICAL"] = {"type": "matrix", "inputs": [f"ADC0.{c['channel']}" for c in spi],
                                 "values": _matrix(np.diag([s / c["counts_per_unit"] for s, c in zip(sign, spi)]))}
        for dof in SPI_DOFS:
            parts[f"{pl}_SPI_{dof}"] = {"type": "filter", "input": f"{pl}_SPICAL.{DOFS.index(dof) + 1}"}
            parts[f"{pl}_DRV_{dof}"] = {"type": "sum", "inputs": [f"{pl}_ISO_{dof}", f"{pl}_SPI_{dof}"]}
            drive[DOFS.index(dof)] = f"{pl}_DRV_{dof}"

    # DOF forces -> coil counts: drive matrix over the chain's DC gain
    coils = {c["name"]: c for c in cm["dac"]}
    counts_per_newton = np.array([1.0 / (coils[n]["volts_per_count"] * coils[n]["newtons_per_volt"])
                                  for n in geo.coil_names])
    cols = [DOFS.index(d) for d in dofs]
    parts[f"{pl}_CART2ACT"] = {"type": "matrix", "inputs": drive,
                               "values": _matrix(counts_per_newton[:, None] * inputs.matrices.drive[:, cols])}
    full_scale = 2 ** (int(p.dac.bits) - 1)
    parts[f"{pl}_WD"] = {"type": "dackill", "inputs": [f"{pl}_CART2ACT.{i + 1}" for i in range(len(geo.coil_names))],
                         "limit": _r(WATCHDOG_FRACTION * full_scale)}
    parts["DAC0"] = {"type": "dac", "card": 0,
                     "channels": {coils[n]["channel"]: f"{pl}_WD.{i + 1}" for i, n in enumerate(geo.coil_names)}}

    fast, slow = int(inputs.rate), 256
    daq: dict[str, int] = {}
    for dof in dofs:
        daq[f"{pl}_BLND_{dof}"] = fast  # the blended error point (X_err in LGWA mode)
        daq[f"{pl}_BLND_{dof}_T360_IN1"] = fast
        daq[f"{pl}_BLND_{dof}_COBRI_IN1"] = fast
        daq[f"{pl}_ISO_{dof}_OUT"] = fast
    if mode == "et" and pl == p.spi.platform:
        daq.update({f"{pl}_SPICAL_{k}": fast for k in range(1, len(DOFS) + 1)})
        daq.update({f"{pl}_SPI_{dof}_OUT": fast for dof in SPI_DOFS})
    if mode == "et" and pl == "P1":
        daq.update({f"{pl}_TILTCAL_2": fast, f"{pl}_TILT2X_OUT": fast})
    for ch_name in geo.t360_names:
        daq[f"{pl}_{ch_name}_OUT"] = slow
    for i in range(len(geo.coil_names)):
        daq[f"{pl}_CART2ACT_{i + 1}"] = slow
    if mode == "lgwa":
        for s in ("SCI_1", "SCI_2", "SCI_3"):
            daq[f"ADC0_{adc[s]['channel']}"] = fast

    return {
        "model": model, "ifo": IFO, "sys": SYS, "dcuid": dcuid,
        "rate": int(inputs.rate), "block": int(inputs.block),
        "foton": f"foton/{fotonfile}.txt",
        "adc": [{"card": 0, "model": p.adc.model, "channels": int(p.adc.channels), "bits": int(p.adc.bits)}],
        "dac": [{"card": 0, "model": p.dac.model, "channels": int(p.dac.channels), "bits": int(p.dac.bits)}],
        "parts": parts,
        "daq": daq,
    }


#: FMs a feedback bank engages only once its loop is closed (they would wind up open)
BOOSTS = ("Boost", "HiGain")


def is_feedback(name: str) -> bool:
    """Whether filter module ``name`` is a feedback bank (isolation or SPI), closed by the closing sequence."""
    return "_ISO_" in name or "_SPI_" in name


def safe_settings(name: str, foton_dir: Path = FOTON_DIR) -> dict[str, float]:
    """The safe settings of the model ``name``: sensors calibrated, loops open.

    Every module gets its start-up switches (INPUT, OUTPUT, DECIMATION).
    Calibration, blend and tilt banks engage all their FMs; the MIMO tilt
    path starts at GAIN 0. The feedback banks (ISO, SPI) engage every FM but
    their boosts and start at GAIN 0: see :func:`closing_sequence`.
    """
    model, pl, mode, dcuid, fotonfile = MODEL_FILES[name]
    ff = foton.read(Path(foton_dir) / f"{fotonfile}.txt")
    values: dict[str, float] = {}
    for module in ff.modules.values():
        req = STARTUP_REQUEST
        for i, sec in module.sections.items():
            if not (is_feedback(module.name) and sec.name in BOOSTS):
                req |= FM_REQUEST[i]
        base = f"{IFO}:{SYS}-{module.name}"
        values[f"{base}_SW1S"] = req & 0xFFFF
        values[f"{base}_SW2S"] = req >> 16
        values[f"{base}_GAIN"] = 0.0 if module.name.endswith("_TILT2X") or is_feedback(module.name) else 1.0
    return values


def closing_sequence(name: str, foton_dir: Path = FOTON_DIR, tramp: float = 5.0) -> list[list[tuple[str, float]]]:
    """How to close the loops from the safe settings, in steps.

    Each step is a list of ``(channel, value)`` writes; let the ramps of a
    step (``tramp`` seconds) finish and the loops settle (some 10 s) before
    the next. Step 1 resets the DAC watchdog; step 2 ramps the feedback
    banks' gains to 1 over ``tramp``; step 3 engages the isolation boosts.
    On a DOF with an SPI loop (platform 2) the SPI bank closes first and
    takes the isolation bank's place in these steps: its gain ramps in step 2,
    its boosts follow one FM per step, and only then does the isolation bank,
    unboosted beside it, ramp its gain. Closed the other way round, the two
    banks share the low-frequency gain while the platforms take up their
    tilt images, and the differential runs to microns, the SPI's rail. Every
    intermediate state is checked stable by :func:`models.write_foton.build`.
    Boost FMs cross-fade in over 10 s (switching type 22).
    """
    model, pl, mode, dcuid, fotonfile = MODEL_FILES[name]
    ff = foton.read(Path(foton_dir) / f"{fotonfile}.txt")
    fb = [m for m in ff.modules.values() if is_feedback(m.name)]
    spi = [m for m in fb if "_SPI_" in m.name]
    spi_dofs = {m.name.rsplit("_", 1)[1] for m in spi}
    iso = [m for m in fb if "_ISO_" in m.name]
    beside_spi = [m for m in iso if m.name.rsplit("_", 1)[1] in spi_dofs]
    first = [m for m in fb if m not in beside_spi]
    engaged = {m.name: [i for i, sec in m.sections.items() if sec.name not in BOOSTS] for m in fb}

    def ramp(banks):
        return ([(f"{IFO}:{SYS}-{m.name}_TRAMP", tramp) for m in banks]
                + [(f"{IFO}:{SYS}-{m.name}_GAIN", 1.0) for m in banks])

    def request(m):
        req = STARTUP_REQUEST
        for i in engaged[m.name]:
            req |= FM_REQUEST[i]
        return [(f"{IFO}:{SYS}-{m.name}_SW1S", req & 0xFFFF), (f"{IFO}:{SYS}-{m.name}_SW2S", req >> 16)]

    steps = [[(f"{IFO}:{SYS}-{pl}_WD_RESET", 1)], ramp(first)]
    boosted = [m for m in iso if m not in beside_spi]
    for m in boosted:
        engaged[m.name] = sorted(m.sections)
    steps.append([w for m in boosted for w in request(m)])
    for label in BOOSTS:
        step = []
        for m in spi:
            engaged[m.name] += [i for i, sec in m.sections.items() if sec.name == label]
            step += request(m)
        if step:
            steps.append(step)
    if beside_spi:
        steps.append(ramp(beside_spi))
    return steps


def dumps_model(doc: dict, name: str) -> str:
    """The model file's text: a header comment, then the YAML."""
    head = (f"# {name}.yaml: written by `python -m models.write_models` from the world's channel map\n"
            f"# and models/geometry_matrices.py; do not edit (change the design and regenerate).\n")
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110)


def main(argv: list[str] | None = None) -> int:
    """Write the model files and their safe snapshots."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=MODELS_DIR, help="directory for the model files")
    ap.add_argument("--block", type=int, default=2, help="samples per block")
    args = ap.parse_args(argv)
    inputs = BudgetInputs.from_world(block=args.block)
    world = World(inputs.p, rate=inputs.rate)
    (args.out / "snap").mkdir(parents=True, exist_ok=True)
    for name, (model, *_rest) in MODEL_FILES.items():
        path = args.out / f"{name}.yaml"
        path.write_text(dumps_model(model_document(name, inputs, world), name))
        snap_path = snap.write(args.out / "snap" / f"{model}_safe.snap", safe_settings(name),
                               comments=f"{model}: designed FMs engaged (models.write_models)")
        print(f"wrote {path} and {snap_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
