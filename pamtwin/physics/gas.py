"""Gas laws of a chamber: eq. (3) and its forms for the twin's state.

``rt_j_kg`` is the product ``r T`` of the specific gas constant and the
temperature, J/kg.
"""
from __future__ import annotations


def pressure_rate(p_pa, q_kg_s, volume_m3, dvolume_ds_m2, sdot_m_s, gas_constant, temperature_k, gamma):
    """Pressure rate of a muscle, eq. (3): ``dp/dt = gamma/V (r T q - p dV/ds sdot)``, Pa/s."""
    return gamma / volume_m3 * (gas_constant * temperature_k * q_kg_s - p_pa * dvolume_ds_m2 * sdot_m_s)


def fixed_volume_pressure_rate(q_kg_s, volume_m3, rt_j_kg, gamma):
    """Eq. (3) for a rigid volume (``dV/dt = 0``): ``dp/dt = gamma r T q / V``, Pa/s."""
    return gamma * rt_j_kg * q_kg_s / volume_m3


def content_rate(theta_pa, p_pa, volume_m3, q_kg_s, rt_j_kg, gamma):
    """Eq. (3) in the polytropic content ``theta = p (V/V_ref)^gamma``, Pa/s.

    ``dtheta/dt = gamma r T q theta / (p V)``: the compression term of eq. (3)
    drops out, so ``theta`` changes only by the mass flow ``q``.
    """
    return gamma * rt_j_kg * q_kg_s * theta_pa / (p_pa * volume_m3)


def content_rate_for_pressure_rate(theta_pa, p_pa, dp_dt_pa_s, volume_m3, dvolume_ds_m2, sdot_m_s, gamma):
    """The content rate that gives the pressure rate ``dp/dt`` at a moving length, Pa/s.

    From ``theta = p (V/V_ref)^gamma``: ``dtheta/dt = theta/p (dp/dt + gamma p dV/ds sdot / V)``.
    """
    return theta_pa / p_pa * (dp_dt_pa_s + gamma * p_pa * dvolume_ds_m2 * sdot_m_s / volume_m3)


def pressure_source_rate(p_cmd_pa, p_pa, tau_s):
    """A first-order pressure source: ``dp/dt = (p_cmd - p) / tau``, Pa/s."""
    return (p_cmd_pa - p_pa) / tau_s
