"""The GEMINI world: two suspended platforms, their sensors, actuators and the ground.

One continuous linear system (see :mod:`sim_hw.lti`) holds, per platform:

- stage-0, a rigid extension of the floor, moving with the ground in six
  DOFs (X, Y, Z, RX, RY, RZ; translations from the NLNM, rotations from the
  chosen tilt scenario plus the horizontal excess, as ``sim_hw.asd`` says);
- stage-1, a 1500 kg rigid body on springs to stage-0, one resonance per DOF
  with viscous damping ``c = m w0 / Q`` on the *relative* velocity, Q = 1/phi:
  ``P_GND = (w0^2 + s w0/Q) / (s^2 + s w0/Q + w0^2)``. The paper's
  hysteretic ``w0^2 (1 + j phi)`` has no time-domain realisation (it is not
  causal); both agree at resonance, and the viscous form falls as 1/f above
  f0 Q (200 Hz) where the hysteretic keeps 1/f^2 (``asd.p_gnd_viscous``);
- six voice coils (three tangential, three vertical at 0.866 m): DAC volts,
  anti-imaging filter, voltage-drive coil driver, ``I = V / (R_tot + s L)``,
  ``F = k_t I``;
- three T360 (three axes each): acceleration of their point of stage-1 plus
  the gravity pickup of tilt ``g theta . (e x z)``, through the velocity
  response 2000 V/(m/s) with its 2nd-order roll-offs; self-noise at their
  output; the LT1125 preamp (gain 10, its noise); the AA filter; the
  switchable whitening;
- six COBRI heads (stage-1 relative to stage-0), an optional tiltmeter, three
  science sensors on platform 1, and on platform 2's card the SPI's six
  differential DOFs (P1 - P2).

The ground displacement is known one sample ahead (the noise bank runs
``world_kernel.LOOKAHEAD`` samples ahead, for the derivative of Z that
makes the minimal-scenario tilt) and enters as its velocity, held over each
sample, so the platform sees the piecewise-linear ground exactly; the DAC volts are held (zero-order hold) as a DAC does.
Noise at the ADC input (200 kHz quantization, AA Johnson, whitening
amplifier, clock jitter) is added to every channel at sampling.

The world starts with stage-1 at rest at its equilibrium on the ground of
sample 0; the suspension rings down from that start in ~Q/(pi f0) = 16 s,
so analyses should skip the first minute or so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import signal

from drivers.base import CardSpec
from filters.jit import compile_for
from filters.packing import PackedArrays
from sim_hw import asd
from sim_hw.cards import AdcCard, DacCard, int32_counts
from sim_hw.geometry import DOFS, platform_geometry
from sim_hw.lti import Assembly, combine, discretize, split_outputs, split_system
from sim_hw.noise import NoiseBank, stream_key
from sim_hw.params import DEFAULT_WORLD, WorldParams, load_world
from sim_hw.world_kernel import (DERIVATIVE_STENCIL, LOOKAHEAD, T_CORE, T_EXTRA, T_INPUTS, WORLD_ARRAYS,
                                 ground_displacement, world_inputs, world_respond, world_step)


def _lowpass_sections(order, corner):
    """Analog Butterworth low-pass as (num, den) sections of order <= 2, unity DC gain."""
    _, poles, _ = signal.butter(order, 2 * np.pi * corner, analog=True, output="zpk")
    out = []
    for p in poles:
        if p.imag > 0:
            continue
        if p.imag < 0:
            w2 = abs(p) ** 2
            out.append(([w2], [1.0, -2 * p.real, w2]))
        else:
            out.append(([-p.real], [1.0, -p.real]))
    return out


def _whitening_sections(zeros, poles):
    """Whitening stages ``(1 + s/wz) / (1 + s/wp)``, unity DC gain."""
    return [([1 / (2 * np.pi * z), 1.0], [1 / (2 * np.pi * p), 1.0]) for z, p in zip(zeros, poles)]


def _inertial_sections(response, f_low, f_high):
    """Acceleration to volts of a velocity seismometer: ``G s/(s^2+sqrt2 wl s+wl^2) wh^2/(s^2+sqrt2 wh s+wh^2)``."""
    wl, wh = 2 * np.pi * f_low, 2 * np.pi * f_high
    return [([response, 0.0], [1.0, np.sqrt(2) * wl, wl**2]), ([wh**2], [1.0, np.sqrt(2) * wh, wh**2])]


def _chain(asm, name, sections, sig):
    for i, (num, den) in enumerate(sections):
        a, b, c, d = signal.tf2ss(num, den)
        (sig,) = asm.block(f"{name}.{i}", a, b, c, d, [sig])
    return sig


def _frozen(a, dtype=float):
    a = np.array(a, dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class AdcChannelModel:
    """One connected ADC channel of :class:`WorldLinearModel`.

    Attributes
    ----------
    platform, name, kind : str
        As :meth:`World.channel_map` names them (``T360_1_X``, ``cobri``...).
    card, channel : int
        Where it sits.
    row : int
        Its row of :attr:`WorldLinearModel.c` and ``d``: the volts at the ADC
        input (through the whitening when it is engaged).
    node_input : int
        Input column of its sensor-node noise (first-order held).
    node_asd : callable
        ``f -> V/rtHz`` of that noise, one-sided, at the sensor output.
    node_terms : tuple of (str, callable)
        Its independent parts, whose quadrature sum is ``node_asd``: an
        inertial sensor's own self-noise (labelled with its kind) and the
        preamp's input noise (``preamp``); one term otherwise.
    """

    platform: str
    card: int
    channel: int
    name: str
    kind: str
    row: int
    node_input: int
    node_asd: Callable
    node_terms: tuple


@dataclass(frozen=True)
class GroundStream:
    """One generated ground-noise stream of :class:`WorldLinearModel`.

    Attributes
    ----------
    name : str
        ``P1_GND_X`` (one platform's own) or ``COMMON_GND_X`` (shared by
        every platform when ``ground.coherence > 0``).
    platform : str
        ``P1``, ``P2`` ... or ``COMMON``.
    dof : str
        ``X`` .. ``RZ``. The rotations carry the excess tilt only: the
        scenario tilt is made from the Z streams (:attr:`WorldLinearModel.tilt`).
    asd : callable
        ``f -> ASD`` of the stream (m/rtHz or rad/rtHz), one-sided.
    mixing : ndarray (6 n_platforms,)
        Stage-0 displacement of every platform DOF (platforms in order, DOFs
        X..RZ) per unit of the stream, before the scenario tilt.
    """

    name: str
    platform: str
    dof: str
    asd: Callable
    mixing: np.ndarray


@dataclass(frozen=True)
class TiltTerm:
    """The scenario tilt of one platform rotation: ``k_z Z + k_dz dZ/dt`` of that platform's Z.

    ``z_dof`` and ``tilt_dof`` index the platform DOFs as
    :attr:`GroundStream.mixing` does; ``dZ/dt`` is the world's central
    difference (:meth:`WorldLinearModel.derivative_response`).
    """

    z_dof: int
    tilt_dof: int
    k_z: float
    k_dz: float


@dataclass(frozen=True)
class WorldLinearModel:
    """The world as the discrete linear system it steps, with every noise it adds.

    Made by :meth:`World.linear_model`. States ``x`` and inputs ``u`` step as

    ``x[k+1] = phi x[k] + gamma u[k] + gamma_next u[k+1][foh]``

    (the exact zero-order hold of :func:`sim_hw.lti.discretize` for the DAC
    volts, the ground velocity and the coil noise; first-order hold, linear
    between samples, for the inputs flagged ``foh``: the sensor-node
    noises). Sample ``k``'s outputs are ``c x[k] + d u[k]``: first the
    connected ADC channels (volts at the ADC input), then the truth signals.
    The ADC counts of channel ``i`` are ``rint(counts_per_volt (y_i + n))``
    with ``n`` the ADC-input noise (white, ``adc_white_sigma`` V per sample)
    plus the clock jitter ``jitter_gain (w[k] - w[k-1])`` of another unit
    white stream ``w``.

    Attributes
    ----------
    rate : float
        Sample rate, Hz.
    phi, gamma, gamma_next : ndarray
        Discrete matrices, ``(n, n)``, ``(n, m)``, ``(n, m_foh)``.
    foh : ndarray of bool (m,)
        First-order-held inputs, in the order of ``gamma_next``'s columns.
    n_core : int
        States ``0 .. n_core - 1`` are the mechanics and actuators; every
        later state belongs to a sensor's readout chain and drives nothing
        but its own chain (``phi[:n_core, n_core:] == 0``).
    input_names : tuple of str
        Name of every input column (``P1.dac.H1``, ``P1.node.T360_1_X`` ...).
    c, d : ndarray
        Output matrices, ``(n_out, n)`` and ``(n_out, m)``.
    adc_channels : tuple of AdcChannelModel
        In row order, platforms in order.
    truth_names : tuple of str
        The truth signals of :attr:`World.truth`, rows ``len(adc_channels)`` on.
    dac_inputs, coil_noise_inputs : dict
        ``{platform: (input column per coil H1..V3)}``: DAC volts (after the
        card's hold) and the coil driver's output noise, volts.
    ground_velocity_inputs : tuple of int
        Input column of the held velocity of every platform DOF's stage-0:
        sample ``k`` holds ``(D[k+1] - D[k]) rate``, ``D`` the displacement.
    ground_streams : tuple of GroundStream
    tilt : tuple of TiltTerm
    stencil : ndarray
        Weights of ``dZ/dt / rate`` at samples ``k - lookahead .. k + lookahead``.
    lookahead : int
        Samples the noise bank runs ahead of the world for that stencil.
    adc_white_sigma : float
        Standard deviation per sample of the ADC-input white noise, V
        (one-sided ASD ``adc_white_sigma / sqrt(rate / 2)``).
    jitter_gain : float
        V per unit of the jitter's white stream (ASD
        ``jitter_gain |z - 1| sqrt(2 / rate)``).
    coil_noise_sigma : float
        Standard deviation per sample of each coil's noise input, V.
    adc_counts_per_volt, dac_volts_per_count : dict
        ``{platform: float}`` of the platform's ADC card and DAC card.
    """

    rate: float
    phi: np.ndarray
    gamma: np.ndarray
    gamma_next: np.ndarray
    foh: np.ndarray
    n_core: int
    input_names: tuple
    c: np.ndarray
    d: np.ndarray
    adc_channels: tuple
    truth_names: tuple
    dac_inputs: dict
    coil_noise_inputs: dict
    ground_velocity_inputs: tuple
    ground_streams: tuple
    tilt: tuple
    stencil: np.ndarray
    lookahead: int
    adc_white_sigma: float
    jitter_gain: float
    coil_noise_sigma: float
    adc_counts_per_volt: dict
    dac_volts_per_count: dict

    def truth_row(self, name: str) -> int:
        """Row of :attr:`c` and :attr:`d` of the truth signal ``name``."""
        try:
            return len(self.adc_channels) + self.truth_names.index(name)
        except ValueError:
            raise KeyError(f"truth signal {name!r}: expected one of {', '.join(self.truth_names)}") from None

    def derivative_response(self, z) -> np.ndarray:
        """Frequency response of the world's ``dZ/dt`` (the stencil times the rate) at ``z = exp(j w T)``."""
        z = np.asarray(z, complex)
        return self.rate * sum(w * z ** (j - self.lookahead) for j, w in enumerate(self.stencil))

    def ground_displacement_response(self, z) -> np.ndarray:
        """Stage-0 displacement of every platform DOF per unit of each ground stream, scenario tilt included.

        Parameters
        ----------
        z : array_like (n_f,)
            ``exp(j 2 pi f / rate)``.

        Returns
        -------
        ndarray (n_f, n_streams, 6 n_platforms), complex
        """
        z = np.asarray(z, complex)
        mix = np.stack([s.mixing for s in self.ground_streams])
        out = np.broadcast_to(mix, (len(z), *mix.shape)).astype(complex)
        dz = self.derivative_response(z)
        for t in self.tilt:
            out[:, :, t.tilt_dof] += (t.k_z + t.k_dz * dz)[:, None] * mix[None, :, t.z_dof]
        return out


class _Channel:
    """One connected ADC channel: its output signals, noise and calibration."""

    def __init__(self, name, kind, node_asd, plain, white=None, info=None, flat=False, node_terms=None):
        self.name, self.kind, self.node_asd, self.flat = name, kind, node_asd, flat
        self.node_terms = tuple(node_terms or ((kind, node_asd),))
        self.plain, self.white = plain, white
        self.info = info or {}
        self.engaged = False


class World:
    """The simulated GEMINI hardware and physics, stepped block by block.

    Parameters
    ----------
    params : sim_hw.params.WorldParams
    rate : int, optional
        Card sample rate in Hz (default: ``world.rate`` of the file).
    seed : int, optional
        Noise seed (default: ``world.seed`` of the file).

    Notes
    -----
    The interface the drivers use (duck-typed): :attr:`rate`,
    :attr:`platforms`, :meth:`cards`, :meth:`step`, :attr:`truth`,
    :meth:`channel_map`. The same seed and the same DAC inputs give the same
    ADC counts whatever block sizes ``step`` is called with. For analysis
    (noise budgets, closed-loop checks), :meth:`linear_model` describes the
    world as the discrete linear system it steps, with every noise it adds.
    """

    def __init__(self, params: WorldParams, rate=None, seed=None):
        self.params = p = params
        self.rate = int(rate if rate is not None else p.world.rate)
        if self.rate > p.adc.converter_rate:
            raise ValueError(f"rate {self.rate} Hz: expected at most the converter's {p.adc.converter_rate:g} Hz")
        self.seed = int(seed if seed is not None else p.world.seed)
        self.platforms = list(p.world.platforms)
        self.geometry = platform_geometry(p)
        #: number of samples stepped so far (card cycles since the start)
        self.cycle = 0
        self._truth_y = None
        self._ahead = None      # (cycle, n, (inputs, ADC noise)) of a prepared step
        self._build()

    @classmethod
    def from_yaml(cls, path=DEFAULT_WORLD, rate=None, seed=0):
        """Load a world file and build the world (``seed=None`` takes the file's seed)."""
        return cls(load_world(path), rate=rate, seed=seed)

    # ------------------------------------------------------------ building

    def _build(self):
        p, geo = self.params, self.geometry
        asm = Assembly()
        inertia = asd.dof_inertia(p)
        k = inertia * (2 * np.pi * np.asarray(p.platform.f0)) ** 2
        c = inertia * 2 * np.pi * np.asarray(p.platform.f0) * np.asarray(p.platform.loss_angle)
        kt = p.coil.kt
        r_tot = asd.coil_total_resistance(p)
        self._inputs = {pl: {} for pl in self.platforms}
        mech = {}
        for pl in self.platforms:
            inp = self._inputs[pl]
            q = asm.states([f"{pl}.q.{d}" for d in DOFS])
            v = asm.states([f"{pl}.v.{d}" for d in DOFS])
            gd = asm.states([f"{pl}.gnd.{d}" for d in DOFS])
            gdot = [asm.input(f"{pl}.gnd_velocity.{d}") for d in DOFS]
            inp["gdot"] = [self._idx(s) for s in gdot]
            currents, inp["dac"], inp["coil_noise"] = [], [], []
            for coil in geo.coil_names:
                vin = asm.input(f"{pl}.dac.{coil}")
                vn = asm.input(f"{pl}.coil_noise.{coil}")  # held: the mechanics low-pass it
                inp["dac"].append(self._idx(vin))
                inp["coil_noise"].append(self._idx(vn))
                vai = _chain(asm, f"{pl}.ai.{coil}", _lowpass_sections(p.dac.ai_order, p.dac.ai_corner), vin)
                drive = vai * p.coil.driver_gain + vn
                # the L/R pole stays a state at every rate: dropping it (I = V / R_tot) would lead the
                # phase by f / f_LR, 2 % at the Nyquist frequency of a 64 Hz world with the 1.5 kHz pole
                (i_coil,) = asm.block(f"{pl}.coil.{coil}", [[-r_tot / p.coil.inductance]],
                                      [[1 / p.coil.inductance]], [[1.0]], [[0.0]], [drive])
                currents.append(i_coil)
            forces = [combine(currents, geo.coil_drive[i] * kt) for i in range(6)]
            acc = []
            for i in range(6):
                a_i = (forces[i] + (q[i] + gd[i] * -1.0) * -k[i] + (v[i] + gdot[i] * -1.0) * -c[i]) * (1 / inertia[i])
                acc.append(a_i)
                asm.set_derivative(q[i], v[i])
                asm.set_derivative(v[i], a_i)
                asm.set_derivative(gd[i], gdot[i])
            mech[pl] = (q, v, gd, acc)
        n_core = asm.n  # mechanics and actuators; every state from here on is a sensor or readout filter

        self._channels = {pl: [] for pl in self.platforms}
        aa = _lowpass_sections(p.adc.aa_order, p.adc.aa_corner)
        wsec = _whitening_sections(p.whitening.zeros, p.whitening.poles)
        w = lambda f: 2 * np.pi * np.asarray(f, float)  # noqa: E731

        def inertial(pl, name, kind, acc_sig, sections, node_asd, node_terms, info):
            node_noise = asm.input(f"{pl}.node.{name}", "foh")
            node = _chain(asm, f"{pl}.{name}.sensor", sections, acc_sig)
            pre = (node + node_noise) * p.preamp.gain
            plain = _chain(asm, f"{pl}.{name}.aa", aa, pre)
            white = _chain(asm, f"{pl}.{name}.wh", wsec, plain)
            ch = _Channel(name, kind, node_asd, plain, white, info, node_terms=node_terms)
            ch.engaged = p.whitening.engaged
            ch.noise_input = self._idx(node_noise)
            self._channels[pl].append(ch)

        def direct(pl, name, kind, sig, cal, node_asd, info, flat=False):
            node_noise = asm.input(f"{pl}.node.{name}", "foh")
            plain = _chain(asm, f"{pl}.{name}.aa", aa, sig * cal + node_noise)
            ch = _Channel(name, kind, node_asd, plain, None, info, flat)
            ch.noise_input = self._idx(node_noise)
            self._channels[pl].append(ch)

        preamp = lambda f: asd.preamp_input_noise_asd(f, p)  # noqa: E731
        t360_own = lambda f: asd.t360_selfnoise_voltage_asd(f, p)  # noqa: E731
        sci_own = lambda f: (  # noqa: E731
            np.abs(asd.science_velocity_response(f, p)) * w(f) * asd.science_selfnoise_asd(f, p))
        t360_node = lambda f: np.hypot(t360_own(f), preamp(f))  # noqa: E731
        sci_node = lambda f: np.hypot(sci_own(f), preamp(f))  # noqa: E731
        for pl in self.platforms:
            q, v, gd, acc = mech[pl]
            for i, name in enumerate(geo.t360_names):
                a_s = combine(acc, geo.t360_sensing[i]) + combine(q, geo.t360_tilt[i])
                inertial(pl, name, "t360", a_s, _inertial_sections(p.t360.response, p.t360.f_low, p.t360.f_high),
                         t360_node, (("t360", t360_own), ("preamp", preamp)),
                         {"unit": "m/s", "volts_per_unit": p.t360.response,
                          "position": geo.t360_position[i].tolist(), "axis": geo.t360_axis[i].tolist()})
            for i, name in enumerate(geo.cobri_names):
                rel = combine(q, geo.cobri_sensing[i]) + combine(gd, -geo.cobri_sensing[i])
                cal = p.cobri.calibration
                direct(pl, name, "cobri", rel, cal, lambda f, cal=cal: cal * asd.cobri_asd(f, p),
                       {"unit": "m", "volts_per_unit": cal, "position": geo.cobri_position[i].tolist(),
                        "axis": geo.cobri_axis[i].tolist()})
            if p.tiltmeter.enabled:
                cal = p.tiltmeter.calibration
                for d in ("RX", "RY"):
                    direct(pl, f"TILT_{d}", "tiltmeter", q[DOFS.index(d)], cal,
                           lambda f, cal=cal: cal * asd.tiltmeter_asd(f, p), {"unit": "rad", "volts_per_unit": cal},
                           flat=True)
            if pl == p.science.platform:
                for i, name in enumerate(geo.science_names):
                    a_s = combine(acc, geo.science_sensing[i]) + combine(q, geo.science_tilt[i])
                    inertial(pl, name, "science", a_s,
                             _inertial_sections(p.science.response, p.science.f_low, p.science.f_high), sci_node,
                             (("science", sci_own), ("preamp", preamp)),
                             {"unit": "m/s", "volts_per_unit": p.science.response,
                              "position": geo.science_position[i].tolist(), "axis": geo.science_axis[i].tolist()})
        if len(self.platforms) >= 2:
            qa, qb = mech[self.platforms[0]][0], mech[self.platforms[1]][0]
            for i, d in enumerate(DOFS):
                lin = i < 3
                cal = p.spi.calibration if lin else p.spi.angular_calibration
                fn = asd.spi_asd if lin else asd.spi_angular_asd
                direct(p.spi.platform, f"SPI_{d}", "spi", qa[i] + qb[i] * -1.0, cal,
                       lambda f, cal=cal, fn=fn: cal * fn(f, p),
                       {"unit": "m" if lin else "rad", "volts_per_unit": cal,
                        "measures": f"{self.platforms[0]}_{d} - {self.platforms[1]}_{d}"}, flat=True)

        truth = {}
        for pl in self.platforms:
            q, v, gd, acc = mech[pl]
            for i, d in enumerate(DOFS):
                truth[f"{pl}_{d}"] = q[i]
                truth[f"{pl}_GND_{d}"] = gd[i]
        if len(self.platforms) >= 2:
            for i, d in enumerate(DOFS):
                truth[f"DIFF_{d}"] = mech[self.platforms[0]][0][i] + mech[self.platforms[1]][0][i] * -1.0
        self._truth_names = list(truth)
        self._asm, self._truth_sigs = asm, list(truth.values())
        self._gnd_states = {pl: [self._sidx(s) for s in mech[pl][2]] for pl in self.platforms}
        self._q_states = {pl: [self._sidx(s) for s in mech[pl][0]] for pl in self.platforms}

        a_mat, b_mat = asm.matrices()
        phi, gam, gam_next = discretize(a_mat, b_mat, 1.0 / self.rate, asm.foh)
        # the kernel's input row k holds u[k] and then u[k+1] of the first-order-held (noise) inputs
        self._n_core = n_core
        self._discrete = (phi, gam, gam_next)
        self._sys = split_system(phi, np.hstack([gam, gam_next]), n_core)
        self.n_states, self.n_inputs = asm.n, asm.m
        self._foh_cols = np.flatnonzero(asm.foh)
        self._make_cards()
        self._make_noise()
        self._make_outputs()
        self._x = np.zeros(asm.n)
        # the bank runs LOOKAHEAD samples ahead of the world (its sample r is the world's r - LOOKAHEAD) and
        # 2 LOOKAHEAD + 1 rows are carried between steps: the derivative of Z needs its neighbours
        self._bank_last = self._bank(2 * LOOKAHEAD + 1)
        d0 = ground_displacement(self._bank_last[:, :self._n_ground], self._k["mg"], *self._tilt, float(self.rate))[0]
        for i, pl in enumerate(self.platforms):
            self._x[self._gnd_states[pl]] = d0[6 * i:6 * (i + 1)]
            self._x[self._q_states[pl]] = d0[6 * i:6 * (i + 1)]
        self._pack()

    @staticmethod
    def _idx(sig):
        (i,) = sig.du
        return i

    @staticmethod
    def _sidx(sig):
        (i,) = sig.cx
        return i

    def _make_cards(self):
        p = self.params
        self._adc, self._dac = {}, {}
        for pl in self.platforms:
            spec = CardSpec("adc", 0, p.adc.model, p.adc.channels, p.adc.bits, self.rate,
                            p.adc.fraction_bits)
            if len(self._channels[pl]) > spec.channels:
                raise ValueError(f"{pl}: {len(self._channels[pl])} signals do not fit a {spec.channels}-channel ADC")
            self._adc[pl] = [AdcCard(spec, p.adc.range, p.adc.fraction_bits, p.adc.overflow_limit)]
            dspec = CardSpec("dac", 0, p.dac.model, p.dac.channels, p.dac.bits, self.rate)
            self._dac[pl] = [DacCard(dspec, p.dac.range, round(p.dac.watchdog * self.rate))]

    def _make_noise(self):
        p = self.params
        names, asds = [], []
        gr = p.ground
        ground_asd = {
            "X": lambda f: asd.ground_horizontal_asd(f, p), "Y": lambda f: asd.ground_horizontal_asd(f, p),
            "Z": lambda f: asd.ground_vertical_asd(f, p), "RX": lambda f: asd.excess_tilt_asd(f, p),
            "RY": lambda f: asd.excess_tilt_asd(f, p), "RZ": lambda f: gr.yaw_noise * np.ones_like(f),
        }  # the scenario tilt is added from Z in the kernel (world_kernel.ground_displacement)
        self._ground_dofs = [d for d in DOFS if not (d == "RZ" and gr.yaw_noise == 0)]
        own = ["_".join(("GND", d)) for d in self._ground_dofs]
        self._coherent = gr.coherence > 0
        self._ground_streams = []  # (platform or COMMON, DOF, ASD) of each ground stream, in bank order
        for pl in self.platforms + (["COMMON"] if self._coherent else []):
            for d, nm in zip(self._ground_dofs, own):
                names.append(f"{pl}_{nm}")
                asds.append(ground_asd[d])
                self._ground_streams.append((pl, d, ground_asd[d]))
        self._n_ground = len(names)
        # flat node noises are plain white streams; the coloured ones go through the multirate bank
        self._node_cols = {}
        for pl in self.platforms:
            cols = []
            for ch in self._channels[pl]:
                if ch.flat:
                    ch.white_sigma = float(ch.node_asd(np.array([1.0]))[0]) * np.sqrt(self.rate / 2)
                else:
                    cols.append((len(names), ch))
                    names.append(f"{pl}_{ch.name}_NODE")
                    asds.append(ch.node_asd)
            self._node_cols[pl] = cols
        self._bank = NoiseBank(asds, names, self.rate, seed=self.seed, fmin=p.world.noise_fmin)

        fs = self.rate
        white = np.sqrt(asd.adc_rounding_asd(p) ** 2 + asd.johnson_asd(p.adc.aa_resistor, p.world.temperature) ** 2
                        + asd.whitening_amp_asd(p) ** 2)
        self._adc_white_sigma = white * np.sqrt(fs / 2)
        # jitter pi f dt V / sqrt(2) as a first difference of white noise (exact at low f, -10 % at fs/4)
        self._jitter_gain = asd.jitter_asd(1.0, p.adc.jitter, 2 * p.adc.range) / (np.sqrt(2 / fs) * 2 * np.pi / fs)
        coil_e = np.sqrt(asd.johnson_asd(asd.coil_total_resistance(p), p.world.temperature) ** 2
                         + p.coil.driver_noise**2)
        self._coil_sigma = coil_e * np.sqrt(fs / 2)
        # the kernel's tables, platforms concatenated: ground mixing, node noises, DAC, white streams, ADC columns
        a = p.ground.coherence ** 0.25
        nd, n_pl = len(self._ground_dofs), len(self.platforms)
        mg = np.zeros((self._n_ground, 6 * n_pl))
        tab = {k: [] for k in ("gdot", "node_src", "node_cols", "dac", "in_keys", "in_sigma", "in_cols",
                               "adc_keys", "jit_keys")}
        for i, pl in enumerate(self.platforms):
            inp, chans = self._inputs[pl], self._channels[pl]
            for j, d in enumerate(self._ground_dofs):
                col = 6 * i + DOFS.index(d)
                if self._coherent:
                    mg[i * nd + j, col] = np.sqrt(1 - a * a)
                    mg[n_pl * nd + j, col] = a
                else:
                    mg[i * nd + j, col] = 1.0
            tab["gdot"] += inp["gdot"]
            tab["node_src"] += [col for col, _ in self._node_cols[pl]]
            tab["node_cols"] += [ch.noise_input for _, ch in self._node_cols[pl]]
            tab["dac"] += inp["dac"]
            flat = [ch for ch in chans if ch.flat]
            # white streams: coil noise and flat sensor-node noise into inputs, then the ADC-input noise per channel
            tab["in_keys"] += [stream_key(self.seed, f"{pl}_{c}_COIL") for c in self.geometry.coil_names]
            tab["in_keys"] += [stream_key(self.seed, f"{pl}_{ch.name}_NODE") for ch in flat]
            tab["in_sigma"] += [self._coil_sigma] * len(inp["coil_noise"]) + [ch.white_sigma for ch in flat]
            tab["in_cols"] += inp["coil_noise"] + [ch.noise_input for ch in flat]
            tab["adc_keys"] += [stream_key(self.seed, f"{pl}_ADC0_{c}_WHITE") for c in range(p.adc.channels)]
            tab["jit_keys"] += [stream_key(self.seed, f"{pl}_ADC0_{c}_JITTER") for c in range(p.adc.channels)]
        self._k = {k: np.array(v, np.uint64 if k.endswith("keys") else (np.float64 if k == "in_sigma" else np.int64))
                   for k, v in tab.items()}
        self._k["mg"] = mg
        # the scenario tilt of each platform from its own vertical ground: theta = (2/D) Z or (1/v) dZ/dt
        rx, ry = asd.tilt_direction(p)
        minimal = p.ground.tilt_scenario == "minimal"
        scale = 1 / p.ground.wave_speed if minimal else 2 / p.platform.leg_spacing
        tz, td, k0, k1 = [], [], [], []
        for i in range(n_pl):
            for d, share in (("RX", rx), ("RY", ry)):
                tz.append(6 * i + DOFS.index("Z"))
                td.append(6 * i + DOFS.index(d))
                k0.append(0.0 if minimal else share * scale)
                k1.append(share * scale if minimal else 0.0)
        self._tilt = (np.array(tz, np.int64), np.array(td, np.int64), np.array(k0), np.array(k1))
        self._k["foh"] = self._foh_cols.astype(np.int64)
        cards = [self._adc[pl][0] for pl in self.platforms]
        per_col = lambda f: np.concatenate([np.full(c.spec.channels, f(c), float) for c in cards])  # noqa: E731
        self._k.update(cpv=per_col(lambda c: c.counts_per_volt), limit=per_col(lambda c: c.limit),
                       low=per_col(lambda c: c.low), high=per_col(lambda c: c.high))
        self._adc_col0 = np.cumsum([0] + [c.spec.channels for c in cards])
        # the cards count their overflows in views of one array, which the kernel increments
        self._adc_overflows = np.zeros(self._adc_col0[-1], np.int64)
        for i, c in enumerate(cards):
            c.overflows = self._adc_overflows[self._adc_col0[i]:self._adc_col0[i + 1]]
        self._share_dac_state()

    def _share_dac_state(self):
        """The DAC cards' state in arrays of the world's, which the kernel updates; the DAC buffer's columns."""
        cards = [(pl, pos, c) for pl in self.platforms for pos, c in enumerate(self._dac[pl])]
        col0 = np.cumsum([0] + [c.spec.channels for _, _, c in cards])
        self._dac_overflows = np.zeros(col0[-1], np.int64)
        self._dac_last = np.zeros(col0[-1], np.int64)
        self._dac_state = np.zeros((len(cards), 3), np.int64)
        chan = []
        for i, (pl, pos, c) in enumerate(cards):
            c.overflows = self._dac_overflows[col0[i]:col0[i + 1]]
            c.last = self._dac_last[col0[i]:col0[i + 1]]
            c.state = self._dac_state[i]
            if pos == 0:  # the platform's coils, in input order, on its first card
                chan += range(col0[i], col0[i] + len(self._inputs[pl]["dac"]))
        self._k["dac_chan"] = np.array(chan, np.int64)
        self._dac_cards = np.array([[col0[i], c.spec.channels, c.low, c.high, c.watchdog_samples]
                                    for i, (_, _, c) in enumerate(cards)], np.int64)
        self._dac_vpc = np.array([c.volts_per_count for _, _, c in cards])
        #: (platform, card position, first and last + 1 DAC buffer column) of every DAC card
        self._dac_slots = [(pl, pos, int(col0[i]), int(col0[i + 1])) for i, (pl, pos, _) in enumerate(cards)]

    def _pack(self):
        """The world's arrays in one table for :func:`sim_hw.world_kernel.world_step`; again when one is replaced."""
        k, bank = self._k, self._bank
        arrays = (self._x, self._bank_last, bank.counter, bank.keys, bank.h, bank.ntaps, bank.gp, bank.wring,
                  bank.yring, k["mg"], *self._tilt, k["gdot"], k["node_src"], k["node_cols"], k["dac"],
                  k["dac_chan"], k["in_keys"], k["in_sigma"], k["in_cols"], k["foh"], k["adc_keys"], k["jit_keys"],
                  self._out_rows, self._out_cols, k["cpv"], k["limit"], k["low"], k["high"], self._adc_overflows,
                  self._dac_cards, self._dac_vpc, self._dac_state, self._dac_overflows, self._dac_last,
                  np.array([self.rate, self._adc_white_sigma, self._jitter_gain], float), *self._sys[1:],
                  *self._outs, self._adc_col0.astype(np.int64))
        self._packed = PackedArrays(WORLD_ARRAYS, arrays, extra=T_EXTRA)
        self._packed.table[T_CORE] = self._sys[0]
        self._packed.table[T_INPUTS] = self.n_inputs

    def _make_outputs(self):
        """Output matrices for the ADC channels (whitened or not, as switched) and the truth."""
        sigs = []
        cols = []
        for i, pl in enumerate(self.platforms):
            for j, ch in enumerate(self._channels[pl]):
                cols.append(self._adc_col0[i] + j)
                sigs.append(ch.white if (ch.white is not None and ch.engaged) else ch.plain)
        self._out_rows = np.arange(len(sigs), dtype=np.int64)
        self._out_cols = np.array(cols, dtype=np.int64)
        self._truth_row0 = len(sigs)
        sigs.extend(self._truth_sigs)
        c_mat, d_mat = self._asm.output_matrices(sigs)
        d_mat = np.hstack([d_mat, np.zeros((len(sigs), len(self._foh_cols)))])
        self._outs = split_outputs(c_mat, d_mat, self._n_core)
        self._n_out = len(sigs)

    # ------------------------------------------------------------ interface

    def cards(self, platform):
        """``(adc_specs, dac_specs)``: the :class:`drivers.base.CardSpec` of one platform's cards."""
        self._check(platform)
        return [c.spec for c in self._adc[platform]], [c.spec for c in self._dac[platform]]

    def _check(self, platform):
        if platform not in self.platforms:
            raise KeyError(f"platform {platform!r}: expected one of {self.platforms}")

    def step(self, dac, n):
        """Advance ``n`` samples.

        Parameters
        ----------
        dac : dict
            ``{platform: [int32 array (n, channels) per DAC card]}``, applied over
            these ``n`` samples. A missing platform, or ``None`` for a card, means
            no block arrived: the card holds its last output until its
            watchdog zeroes it.
        n : int

        Returns
        -------
        dict
            ``{platform: [int32 array (n, channels) per ADC card]}``, sampled at
            the start of each of these samples (before this block's DAC acts).
        """
        n = int(n)
        if n <= 0:
            raise ValueError(f"step: expected n > 0 samples, got {n}")
        buf, present, counts, y = self._step_buffers(n)
        for i, (pl, pos, a, b) in enumerate(self._dac_slots):  # a malformed block is refused before anything moves
            blocks = (dac or {}).get(pl)
            block = blocks[pos] if blocks is not None and pos < len(blocks) else None
            if block is None:
                continue
            if np.shape(block) != (n, b - a):
                raise ValueError(f"{pl} DAC{self._dac[pl][pos].spec.index}: expected a block of shape "
                                 f"({n}, {b - a}), got {np.shape(block)}")
            buf[:, a:b] = int32_counts(block)
            present[i] = 1
        if self._ahead is None:
            world_step(self._packed.table, self.cycle, buf, present, counts, y)
        else:
            cycle, m, (u, adc_noise) = self._ahead
            if (cycle, m) != (self.cycle, n):
                raise ValueError(f"step of {n} samples at cycle {self.cycle}: prepared for {m} samples "
                                 f"at cycle {cycle}")
            world_respond(self._packed.table, buf, present, u, adc_noise, counts, y)
            self._ahead = None
        adc = {}
        for i, pl in enumerate(self.platforms):
            a, b = self._adc_col0[i], self._adc_col0[i + 1]
            adc[pl] = [counts[n * a:n * b].reshape(n, b - a)]
        self._truth_y, self._truth = y, None
        self.cycle += n
        return adc

    def prepare(self, n):
        """Make now the part of the next step that no DAC block moves (the noise bank, the ground, the white streams, the ADC noise).

        The next :meth:`step`, which must be of ``n`` samples, then does only
        the rest, with the same result. A real-time card host calls it while
        it waits for the DAC blocks, so that less is left to do after them.

        Raises
        ------
        ValueError
            A step is prepared already.
        """
        if self._ahead is not None:
            raise ValueError(f"prepare at cycle {self.cycle}: a step of {self._ahead[1]} samples is "
                             "prepared already")
        self._ahead = (self.cycle, int(n), world_inputs(self._packed.table, self.cycle, int(n)))

    def _step_buffers(self, n):
        """The arrays one step of ``n`` samples fills: DAC counts, their presence, ADC counts, outputs."""
        return (np.empty((n, self._dac_slots[-1][3]), np.int32),
                np.zeros(len(self._dac_slots), np.uint8),
                np.empty(n * self._adc_col0[-1], np.int32),
                np.empty((n, self._n_out)))

    def warm_up(self, n):
        """Compile :meth:`step` and :meth:`prepare` for blocks of ``n`` samples (or load them from numba's cache); step nothing.

        A real-time card host calls it before its clock starts, so that its
        first block does not wait for the compiler (tens of seconds on a cold cache).
        """
        n = int(n)
        buf, present, counts, y = self._step_buffers(n)
        compile_for(world_step, self._packed.table, self.cycle, buf, present, counts, y)
        compile_for(world_inputs, self._packed.table, self.cycle, n)
        u, adc_noise = np.zeros((n + 1, self.n_inputs)), np.zeros((n, self._adc_col0[-1]))
        compile_for(world_respond, self._packed.table, buf, present, u, adc_noise, counts, y)

    @property
    def truth(self):
        """Physical truth of the last step's samples: ``{name: float64 array (n,)}`` (empty before the first)."""
        if self._truth_y is None:
            return {}
        if self._truth is None:
            y, r0 = self._truth_y, self._truth_row0
            self._truth = {nm: y[:, r0 + i].copy() for i, nm in enumerate(self._truth_names)}
        return self._truth

    @property
    def noise_streams(self) -> tuple[str, ...]:
        """Names of the seeded noise streams the world generates, one column each."""
        return self._bank.names

    def channel_map(self, platform):
        """Which signal sits on which card channel, with its calibration.

        Returns
        -------
        dict
            ``{"adc": [...], "dac": [...]}``. Each ADC entry: ``card``,
            ``channel``, ``name`` (e.g. ``T360_1_X``, ``COBRI_V2``, ``SPI_RY``),
            ``kind``, ``unit`` (of the physical quantity), ``volts_per_unit``
            at the sensor output in band, ``gain`` of the analog chain before
            the AA filter, ``whitening`` (``zeros``/``poles`` in Hz, unity DC
            gain, ``engaged``) or None, ``counts_per_volt`` and
            ``counts_per_unit`` (in band, whitening at DC); inertial sensors add
            ``position`` and ``axis``. Each DAC entry: ``card``, ``channel``,
            ``name`` (coil ``H1..V3``), ``volts_per_count``,
            ``newtons_per_volt`` (k_t x driver gain / R_tot, below the AI corner),
            ``position``, ``axis``.
        """
        self._check(platform)
        p, geo = self.params, self.geometry
        adc_card = self._adc[platform][0]
        out = []
        for i, ch in enumerate(self._channels[platform]):
            gain = p.preamp.gain if ch.white is not None else 1.0
            wh = ({"zeros": list(p.whitening.zeros), "poles": list(p.whitening.poles), "engaged": ch.engaged}
                  if ch.white is not None else None)
            e = {"card": 0, "channel": i, "name": ch.name, "kind": ch.kind, "gain": gain, "whitening": wh,
                 "counts_per_volt": adc_card.counts_per_volt, **ch.info}
            e["counts_per_unit"] = e["volts_per_unit"] * gain * adc_card.counts_per_volt
            out.append(e)
        dcard = self._dac[platform][0]
        npv = p.coil.kt * p.coil.driver_gain / asd.coil_total_resistance(p)
        dac = [{"card": 0, "channel": i, "name": nm, "volts_per_count": dcard.volts_per_count,
                "newtons_per_volt": npv, "position": geo.coil_position[i].tolist(), "axis": geo.coil_axis[i].tolist()}
               for i, nm in enumerate(geo.coil_names)]
        return {"adc": out, "dac": dac}

    def linear_model(self) -> WorldLinearModel:
        """The world as the discrete linear system it steps, for analysis (a noise budget, a closed loop).

        Returns
        -------
        WorldLinearModel
            The matrices the world steps, its ADC channels read as the
            whitening is switched now, its truth signals, and every noise
            input with its level: together they give the exact response of
            any ADC channel or truth signal to the DAC volts and to each
            noise source (the ADC counts add the rounding to the card's LSB
            and the saturation, which are not linear).

        Notes
        -----
        A snapshot: switching a channel's whitening later does not change
        it; call again.
        """
        asm = self._asm
        phi, gam, gam_next = self._discrete
        chans, sigs = [], []
        for i, pl in enumerate(self.platforms):
            for j, ch in enumerate(self._channels[pl]):
                chans.append(AdcChannelModel(pl, 0, j, ch.name, ch.kind, len(sigs), ch.noise_input, ch.node_asd,
                                             ch.node_terms))
                sigs.append(ch.white if (ch.white is not None and ch.engaged) else ch.plain)
        c, d = asm.output_matrices(sigs + self._truth_sigs)
        mg = self._k["mg"]
        streams = tuple(GroundStream(f"{pl}_GND_{dof}", pl, dof, fn, _frozen(mg[s]))
                        for s, (pl, dof, fn) in enumerate(self._ground_streams))
        tilt = tuple(TiltTerm(int(zc), int(dst), float(k0), float(k1)) for zc, dst, k0, k1 in zip(*self._tilt))
        return WorldLinearModel(
            rate=float(self.rate), phi=_frozen(phi), gamma=_frozen(gam), gamma_next=_frozen(gam_next),
            foh=_frozen(asm.foh, bool), n_core=self._n_core, input_names=tuple(asm.input_names),
            c=_frozen(c), d=_frozen(d), adc_channels=tuple(chans), truth_names=tuple(self._truth_names),
            dac_inputs={pl: tuple(self._inputs[pl]["dac"]) for pl in self.platforms},
            coil_noise_inputs={pl: tuple(self._inputs[pl]["coil_noise"]) for pl in self.platforms},
            ground_velocity_inputs=tuple(int(i) for i in self._k["gdot"]), ground_streams=streams, tilt=tilt,
            stencil=_frozen(DERIVATIVE_STENCIL), lookahead=LOOKAHEAD, adc_white_sigma=float(self._adc_white_sigma),
            jitter_gain=float(self._jitter_gain), coil_noise_sigma=float(self._coil_sigma),
            adc_counts_per_volt={pl: self._adc[pl][0].counts_per_volt for pl in self.platforms},
            dac_volts_per_count={pl: self._dac[pl][0].volts_per_count for pl in self.platforms})

    def set_whitening(self, platform, channel, engaged):
        """Switch the analog whitening of one ADC channel (by name or number) in or out."""
        self._check(platform)
        chans = self._channels[platform]
        ch = chans[channel] if isinstance(channel, int) else next((c for c in chans if c.name == channel), None)
        if ch is None or ch.white is None:
            raise KeyError(f"{platform} channel {channel!r}: expected a channel with whitening "
                           f"({[c.name for c in chans if c.white is not None]})")
        ch.engaged = bool(engaged)
        self._make_outputs()
        self._pack()

    def adc_overflows(self, platform):
        """Per-channel overflow counts (int64 array per ADC card) since the last reset."""
        self._check(platform)
        return [c.overflows.copy() for c in self._adc[platform]]

    def dac_overflows(self, platform):
        """Per-channel clipped-sample counts (int64 array per DAC card)."""
        self._check(platform)
        return [c.overflows.copy() for c in self._dac[platform]]

    def dac_watchdog(self, platform):
        """``(tripped, trips)`` of each DAC card's AI-chassis watchdog."""
        self._check(platform)
        return [(c.tripped, c.trips) for c in self._dac[platform]]
