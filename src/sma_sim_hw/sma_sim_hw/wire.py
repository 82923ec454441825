"""A bank of SMA wires: thermal, phase, constitutive and resistance models.

Per wire the state is temperature T [K], martensite fraction xi, oriented strain eps_d and
stress sigma [Pa], plus the kinetic reference ``h_A``, ``g_M`` of the last effective
temperatures (:mod:`.phase`). One call of :meth:`WireBank.step` advances, per wire, the heat
balance under the given current (power from the resistance at the start of the step), then
the phase fraction and the stress *together* at the wire's new geometric strain (the implicit
solve of :mod:`.phase`).

The wires are few (3 to 6 per robot), so the state is kept in plain Python floats and the step
is a loop of scalar arithmetic: numpy's per-call overhead (about 1 us per ufunc) would cost
more than the arithmetic itself.

Geometry of one wire (robot description): ``length`` is one leg along the section at the
installed prestrain, ``strands`` legs in series electrically (the V-shaped wire is one wire
folded in two) and in parallel mechanically (both legs pull).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from sma_description.material import Material

from .constitutive import recover_transformation_strain, stress_update
from .phase import TINY, cooling_shape, heating_shape, solve_forward, solve_reverse
from .resistance import resistivity, wire_resistance
from .thermal import thermal_step

__all__ = ['WireBank']


class WireBank:
    """Physics of ``n`` wires of one material.

    Parameters
    ----------
    wires : sequence of sma_description.Wire
        The wires (diameter, length, strands, prestrain are used).
    material : Material
    ambient : float
        Ambient temperature [K]; the wires start there, fully martensitic, at their prestrain.
    relaxation_time : float
        Phase relaxation time outside a transformation band [s].
    """

    def __init__(self, wires: Sequence, material: Material, ambient: float,
                 relaxation_time: float) -> None:
        m = material
        self.m = m
        self.ambient = float(ambient)
        self.relaxation_time = float(relaxation_time)
        self.n = n = len(wires)
        dia = [float(w.diameter) for w in wires]
        self.strands = [float(w.strands) for w in wires]
        leg = [float(w.length) for w in wires]
        self.prestrain = [float(w.prestrain) for w in wires]
        self.area = [math.pi * d * d / 4.0 for d in dia]                  # m^2, one strand
        installed = [lg * s for lg, s in zip(leg, self.strands)]        # m, whole wire
        self.austenite_length = [x / (1.0 + p) for x, p in zip(installed, self.prestrain)]
        self.volume = [a * la for a, la in zip(self.area, self.austenite_length)]   # m^3
        self.heat_capacity = [m.density * v * m.specific_heat for v in self.volume]
        self.conductance = [m.convection_coefficient * math.pi * d * x
                            for d, x in zip(dia, installed)]
        # elastic stiffness of a taut wire along its path (all strands), upper bound [N/m]
        e_max = max(m.austenite_modulus, m.martensite_modulus)
        self.axial_stiffness = [s * e_max * a / (lg / (1.0 + p)) for s, a, lg, p in
                                zip(self.strands, self.area, leg, self.prestrain)]
        self._force_per_stress = [a * s for a, s in zip(self.area, self.strands)]
        self.temperature = [self.ambient] * n
        self.xi = [1.0] * n
        self.strain = list(self.prestrain)
        self.stress = [0.0] * n
        self.eps_d = [0.0] * n
        self._h = [0.0] * n
        self._g = [0.0] * n
        for j in range(n):
            self.stress[j], self.eps_d[j] = stress_update(
                self.strain[j], min(self.prestrain[j], m.transformation_strain), 1.0,
                m.austenite_modulus, m.martensite_modulus, m.transformation_strain,
                m.detwinning_stress)
            self._h[j] = heating_shape(self.ambient - self.stress[j]
                                       / m.stress_coefficient_austenite,
                                       m.austenite_start, m.austenite_finish)
            self._g[j] = cooling_shape(self.ambient - self.stress[j]
                                       / m.stress_coefficient_martensite,
                                       m.martensite_finish, m.martensite_start)
        # R = rho L_A^2 (1 + eps)^2 / V: the geometric factor L_A^2 / V [1/m] per wire
        self._length_factor = [la * la / v for la, v in zip(self.austenite_length, self.volume)]
        self.joule_energy = [0.0] * n
        self.convected_energy = [0.0] * n
        self.resistances = [self._resistance(j) for j in range(n)]

    # ------------------------------------------------------------------------------------
    def _resistance(self, j: int) -> float:
        m = self.m
        xi = self.xi[j]
        e = m.austenite_modulus + xi * (m.martensite_modulus - m.austenite_modulus)
        rho = resistivity(xi, self.temperature[j], m.resistivity_martensite,
                          m.resistivity_austenite, m.resistivity_tc_martensite,
                          m.resistivity_tc_austenite, m.reference_temperature,
                          m.resistivity_mixing_exponent)
        return wire_resistance(rho, self._length_factor[j], self.eps_d[j] + self.stress[j] / e)

    def material_strain(self) -> NDArray:
        """Strain of each wire's own length [1] (larger than the path strain when slack)."""
        m = self.m
        return np.array([ed + s / (m.austenite_modulus + x * (m.martensite_modulus
                                                              - m.austenite_modulus))
                         for ed, s, x in zip(self.eps_d, self.stress, self.xi)])

    def resistance(self) -> NDArray:
        """True resistance [Ohm] of every wire (a new array)."""
        return np.array(self.resistances)

    def forces(self) -> list[float]:
        """Tension [N] of every wire, all strands together (a new list)."""
        return [s * k for s, k in zip(self.stress, self._force_per_stress)]

    def force(self) -> NDArray:
        """Tension [N] of every wire, all strands together (a new array)."""
        return np.array(self.forces())

    def step(self, current: Sequence[float], strain: Sequence[float], dt: float) -> None:
        """Advance every wire by ``dt`` [s] under ``current`` [A] at path ``strain`` [1]."""
        m = self.m
        e_a, e_m = m.austenite_modulus, m.martensite_modulus
        eps_t, s_cr = m.transformation_strain, m.detwinning_stress
        c_a, c_m = m.stress_coefficient_austenite, m.stress_coefficient_martensite
        a_s, a_f = m.austenite_start, m.austenite_finish
        m_s, m_f = m.martensite_start, m.martensite_finish
        rho_m, rho_a = m.resistivity_martensite, m.resistivity_austenite
        tc_m, tc_a, t_ref = m.resistivity_tc_martensite, m.resistivity_tc_austenite, \
            m.reference_temperature
        n_mix = m.resistivity_mixing_exponent
        relax = math.exp(-dt / self.relaxation_time)
        for j in range(self.n):
            i = current[j]
            power = i * i * self.resistances[j]
            temp, convected = thermal_step(self.temperature[j], power, self.conductance[j],
                                           self.heat_capacity[j], self.ambient, dt)
            self.temperature[j] = temp
            self.joule_energy[j] += power * dt
            self.convected_energy[j] += convected
            eps = strain[j]
            xi0, ed0 = self.xi[j], self.eps_d[j]
            h0, g0 = self._h[j], self._g[j]
            sig, ed = stress_update(eps, ed0, xi0, e_a, e_m, eps_t, s_cr)
            th = temp - sig / c_a
            h = 1.0 if th <= a_s else 0.0 if th >= a_f else heating_shape(th, a_s, a_f)
            xi = xi0
            if xi0 > 0.0 and (h < h0 or h <= TINY):
                if TINY < h0 and h < h0:
                    # reverse transformation; the oriented strain recovers in proportion

                    def theta_a(x: float, eps=eps, ed0=ed0, xi0=xi0, temp=temp) -> float:
                        ed_x = recover_transformation_strain(ed0, xi0, x, eps_t)
                        return temp - stress_update(eps, ed_x, x, e_a, e_m, eps_t,
                                                    s_cr)[0] / c_a

                    xi = solve_reverse(xi0, h0, theta_a, a_s, a_f)
                else:
                    xi = xi0 * relax                     # outside the band: relax
                ed = recover_transformation_strain(ed0, xi0, xi, eps_t)
                sig, ed = stress_update(eps, ed, xi, e_a, e_m, eps_t, s_cr)
            else:
                th = temp - sig / c_m
                g = 0.0 if th <= m_f else 1.0 if th >= m_s else cooling_shape(th, m_f, m_s)
                if xi0 < 1.0 and (g < g0 or g <= TINY):
                    if TINY < g0 and g < g0:
                        # forward transformation; new martensite is oriented by the stress

                        def theta_m(x: float, eps=eps, ed0=ed0, temp=temp) -> float:
                            return temp - stress_update(eps, ed0, x, e_a, e_m, eps_t,
                                                        s_cr)[0] / c_m

                        xi = solve_forward(xi0, g0, theta_m, m_s, m_f)
                    else:
                        xi = 1.0 - (1.0 - xi0) * relax
                    sig, ed = stress_update(eps, ed0, xi, e_a, e_m, eps_t, s_cr)
            self.xi[j], self.eps_d[j], self.stress[j], self.strain[j] = xi, ed, sig, eps
            th = temp - sig / c_a
            self._h[j] = 1.0 if th <= a_s else 0.0 if th >= a_f else heating_shape(th, a_s, a_f)
            th = temp - sig / c_m
            self._g[j] = 0.0 if th <= m_f else 1.0 if th >= m_s else cooling_shape(th, m_f, m_s)
            rho = resistivity(xi, temp, rho_m, rho_a, tc_m, tc_a, t_ref, n_mix)
            self.resistances[j] = wire_resistance(rho, self._length_factor[j],
                                                  ed + sig / (e_a + xi * (e_m - e_a)))
