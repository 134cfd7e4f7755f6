"""Where the simulation departs from the paper, and why — the one list.

:data:`DEPARTURES` is the single source of this list: the HTML report renders it (section
"How our simulation departs from the paper") and ``docs/DEPARTURES.md`` (below its heading
"Where the simulation departs from the paper, and why", which the README points to) is
:func:`to_markdown` verbatim (``tests/test_departures.py`` asserts the two are equal, so they
cannot drift).  Each entry says what we do, why, which test
or measurement shows it, and the configuration key(s) that switch or size it;
:func:`config_values` reads those keys' values from a resolved configuration (testbed keys
through the testbed preset) so the report shows what the run actually used.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InvalidInputError

__all__ = ["Departure", "DEPARTURES", "to_markdown", "config_values", "DOC_PATH", "DOC_HEADING"]

#: The document (relative to the repository root) whose section under :data:`DOC_HEADING` is
#: :func:`to_markdown`.
DOC_PATH = "docs/DEPARTURES.md"
#: The heading of that section.
DOC_HEADING = "# Where the simulation departs from the paper, and why"


@dataclass(frozen=True)
class Departure:
    """One place where the simulation (or the analysis) is not the paper's experiment.

    ``title``: a short name; ``what``: what we do; ``why``: the reason (a measurement or a
    reading of the paper); ``evidence``: the test(s) or measurement that show it;
    ``config``: the configuration keys involved (dotted; ``()`` if none).
    """

    title: str
    what: str
    why: str
    evidence: str
    config: tuple[str, ...] = ()


DEPARTURES: tuple[Departure, ...] = (
    Departure(
        "Reflected rotor inertia is required",
        "The testbed's joints carry the drives' reflected rotor inertia (preset lwr4: 10 % of Jubien et al. 2014, "
        "0.201 … 0.0399 kg m²) and the controllers' model a nominal armature of 0.1 kg m² per joint.",
        "On the link-side model alone (M₇₇ ≈ 1.2e-4 kg m²) the paper's gains are unstable at Ts = 5 ms "
        "(K_Dq·Ts/M₇₇ ≈ 400); the real LWR4+ has the rotors, the paper's model does not say.",
        "tests/controllers/test_tidfl_tpid.py::test_tpid_with_paper_gains_is_unstable_without_armature, "
        "tests/sim/test_sim_trial.py::test_paper_tpid_on_plant_without_armature_diverges_with_partial_log",
        ("sim.testbed.rotor_inertia_fraction", "sim.testbed.controller_armature"),
    ),
    Departure(
        "F/T low-pass at 5 Hz",
        "The force/torque reading passes a first-order low-pass with a 5 Hz cut-off before the admittance.",
        "The sensor also measures the payload's inertial force; with the paper's M_d the apparent translational "
        "mass is M_d/4 = 0.375 kg < 0.44 kg (the payload), and unfiltered the wrench experiment diverges for TPID and TAC.",
        "rerun the wrench experiment with --set sim.testbed.ft_filter_hz=0",
        ("sim.testbed.ft_filter_hz",),
    ),
    Departure(
        "Tool weight and F/T offsets removed with an identified model",
        "The testbed's sensor carries a 0.1 kg tool plate and has offsets (0.05, −0.03, 0.08 N; 1e-3, −1e-3, "
        "5e-4 N m). Presets lwr4 and panda remove them with the model identified by `dqadmittance calibrate` "
        "(least squares over the 8 static poses of the shipped set, dqadmittance.sim.ft_calibration: mass "
        "0.09984 kg, CoM 5.002 mm on the flange axis, offsets within 0.001 N and 5e-5 N m), not with the true one; "
        "the ideal presets remove the exact model and leave the offsets (tool_compensation = \"exact\"). The "
        "report's value is the model used: \"exact\", or mass [kg], CoM (3) [m], force offset (3) [N], torque "
        "offset (3) [N m].",
        "The paper does not describe its tool or its F/T calibration; on a real arm the tool model is identified, "
        "and its error rotates with the tool: each 0.1 N of it moves x_c by 4 f / K_d = 4 mm with the paper's gains "
        "(measured 4.00 mm; docs/CALIBRATION.md).",
        "tests/sim/test_ft_calibration.py::test_shipped_calibration_meets_the_issue_accuracy_and_is_what_calibrate_makes, "
        "tests/sim/test_ft_calibration.py::test_a_wrong_calibration_drifts_the_arm_by_4f_over_Kd",
        ("sim.testbed.tool_compensation", "sim.testbed.tool_mass"),
    ),
    Departure(
        "Friction kept behind the torque loop",
        "Preset lwr4 keeps 10 % of the identified motor-side friction (1.44 … 0.16 N m s/rad viscous, "
        "1.19 … 0.47 N m Coulomb), unknown to the controllers.",
        "The LWR4+ commands joint torque through an inner torque loop that shrinks motor-side friction by about "
        "1/(1 + K_T) (Albu-Schäffer et al. 2007); K_T ≈ 9 is our assumption (not published). The paper does not "
        "mention friction.",
        "tests/sim/test_sim_plant.py::test_coulomb_friction_holds_below_its_level_and_slips_above",
        ("sim.preset", "sim.testbed.friction_viscous_fraction", "sim.testbed.friction_coulomb_fraction"),
    ),
    Departure(
        "TAC's projection: Fig. 3's reading",
        "The default projects when the nominal update keeps the estimate outside Ω (Fig. 3's caption); the printed "
        "eq. 26 is available as tac.projection = \"eq26\".",
        "Read literally, eq. 26 leaves â₇ below Ω, and then cond(M + D̄) > cond(M): the opposite of the method's aim "
        "(docs/CONTROLLERS.md).",
        "tests/controllers/test_tac.py::test_literal_eq26_projection_leaves_an_estimate_outside",
        ("tac.projection",),
    ),
    Departure(
        "TAC's update: forward Euler, unbounded (the paper's law); a bounded update and a clip onto Ω are options, off by default",
        "â advances by Ts·â̇ of eq. 26 at every step. tac.rate_limit > 0 bounds |â̇ᵢ| and tac.clip_to_region clips each "
        "âᵢ into its sub-interval of Ω after the update; both are off by default (the paper says neither). Where an "
        "eigenvalue σᵢ + âᵢ of M + D̄ is ≤ 0, cond(M + D̄) is logged as +inf and the step flagged (diag_md_indefinite): "
        "a violation of cond(M + D̄) < cond(M), never an improvement.",
        "Inside Ω the nominal rate −L Yᵀ s is unbounded: one Euler step can leave Ω by any amount (measured: â₃ jumps "
        "to 3730 kg m² in one step, and â₇ to −0.17, making M + D̄ indefinite), and the projection returns at L·Λ = "
        "1 kg m²/s only (docs/CONTROLLERS.md, 'How far one step of â can go').",
        "tests/compiled/test_compiled_inner.py::test_departures_are_off_by_default_and_the_paper_step_is_unchanged, "
        "tests/compiled/test_compiled_inner.py::test_indefinite_m_plus_dbar_gives_inf_and_the_flag_in_both_backends",
        ("tac.rate_limit", "tac.clip_to_region", "tac.Lambda"),
    ),
    Departure(
        "An ablation controller: TAC without D̄ (not in the default campaign)",
        "Controller tac_nodbar is TAC's law with Y â ≡ 0 (â ≡ 0, no adaptation), the same code path. The default "
        "campaign runs the paper's three controllers; campaign.controllers may add it (the study --study ablation "
        "does), and then the report judges 'D̄ improves the error / the control signal / failures' on TAC vs TAC "
        "without D̄, leaving the paper's tables and tests as they are.",
        "The paper never runs TAC without D̄, so it cannot show what D̄ itself does; the ablation is that comparison.",
        "tests/controllers/test_tac.py::test_tac_without_dbar_converges_with_exactly_no_conditioning, "
        "tests/experiments/test_exp_campaign.py::test_a_real_campaign_with_the_ablation_judges_the_dbar_claims_beside_the_papers",
        ("campaign.controllers",),
    ),
    Departure(
        "TPID limit-cycles in the wrench experiment",
        "Measured, not tuned away: with the payload on, TPID oscillates at about 30 Hz on joints 6–7 (the torque capped by the 38 N m limit); TIDFL and TAC stay smooth.",
        "TPID's unit-inertia law, the admittance and the payload's inertial force close a loop that is unstable at "
        "Ts = 5 ms; TPID is smooth at Ts ≤ 2 ms.",
        "Fig. 5 of the report (TPID on its own rows); rerun with --set sim.Ts=0.002",
        ("sim.Ts",),
    ),
    Departure(
        "Campaign draws are not screened (the paper's procedure); a screen is an option",
        "Every drawn (q0, q_d) pair is run, as in Section 5.3. Optionally (campaign.screen = true, off by default) "
        "draws whose reference path meets a kinematic singularity (σ₆(J) < 0.02) are redrawn.",
        "Screening is not in the paper, and it removes exactly the draws where the controllers differ most in failing.",
        "tests/experiments/test_exp_screening.py::test_screened_pairs_all_pass_and_unscreened_differ",
        ("campaign.screen", "campaign.screen_sigma_min"),
    ),
    Departure(
        "Failures are outcomes",
        "A trial that diverges (or is stopped by the optional speed reflex) is its controller's failure: counted per "
        "controller and tested on the same pairs (Cochran's Q, exact McNemar). The paper's Tables 2-4 use the "
        "complete pairs (every controller ok); the excluded pairs are listed. Sensor faults are never counted "
        "against a controller.",
        "The paper reports no failures; dropping or retrying them would bias the comparison towards the method "
        "that fails most.",
        "tests/analysis/test_report.py::test_campaign_sections_failures_paired_claims_added",
        ("sim.testbed.speed_reflex",),
    ),
    Departure(
        "Damped least-squares pseudoinverse: an option, off by default",
        "gains.pinv = \"dls\" replaces J⁺ in every inner loop by a damped least-squares inverse that damps only "
        "where σ₆(J) < ε; the default (\"paper\") is the paper's J⁺.",
        "Near a singularity J⁺ makes the inner loops blow up; the option shows how much of a failure is the "
        "pseudoinverse. Off by default because the paper uses J⁺.",
        "tests/controllers/test_dls.py::test_dls_is_the_paper_pinv_to_the_bit_where_undamped",
        ("gains.pinv", "gains.dls_epsilon", "gains.dls_lambda_max"),
    ),
    Departure(
        "Sensor plausibility guard with hold-last-good",
        "An implausible encoder or F/T reading (non-finite, out of range, or an impossible jump) is replaced by the "
        "channel's last good value for at most 20 ms; beyond that the trial stops with status sensor_fault.",
        "A real controller never acts on a NaN or a dropout; a sensor fault is not a controller failure, so it is "
        "reported apart from the failures.",
        "tests/faults/test_sensor_faults.py::test_ft_dropout_long_stops_as_sensor_fault_not_diverged",
        ("sim.testbed.sensor_checks", "sim.testbed.sensor_hold_time"),
    ),
    Departure(
        "Inner gains designed for arms other than the LWR4+",
        "The LWR4+ keeps the paper's joint gains (25, 10, 10). On the Panda and a URDF arm the inner loops' gains "
        "default to gains designed for the arm (gains.K_Pq, K_Dq, K_Iq = \"auto\", dqadmittance.inner_gains): the "
        "poles of each task direction at −ω (all three), ω the largest that the sampled loop's margin and the torque "
        "budget allow at the trial's Ts and q0 (docs/GAINS.md).",
        "The paper's gains were tuned for the LWR4+ at 5 ms. On the Panda, under a 10 N push against a 500 N/m "
        "admittance, the effector yields 37–137 mm where x_c yields 20 mm; raised by hand they destabilise the light "
        "wrist at 1 kHz.",
        "tests/sim/test_designed_gains.py::test_effector_follows_the_admittance_with_the_designed_gains, "
        "tests/sim/test_designed_gains.py::test_the_paper_gains_do_not_meet_the_target_on_the_panda",
        ("gains.K_Pq", "gains.K_Dq", "gains.K_Iq"),
    ),
)


def to_markdown(departures: tuple[Departure, ...] = DEPARTURES) -> str:
    """The body of :data:`DOC_PATH`'s section: one bullet per departure (what — why — evidence — keys)."""
    lines = []
    for d in departures:
        keys = ", ".join(f"`{k}`" for k in d.config)
        text = f"- **{d.title}.** {d.what} *Why:* {d.why} *Evidence:* {d.evidence}."
        if keys:
            text += f" *Config:* {keys}."
        lines.append(text)
    lines.append("")
    lines.append("The report (section \"How our simulation departs from the paper\") renders this same list from "
                 "`dqadmittance.departures`, with the values of the keys in the run.")
    return "\n".join(lines) + "\n"


def _lookup(config: Mapping[str, Any], key: str) -> Any:
    node: Any = config
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(key)
        node = node[part]
    return node


def config_values(departure: Departure, config: Mapping[str, Any]) -> dict[str, Any]:
    """``{key: value}`` of the departure's configuration keys in a resolved configuration
    (``ExperimentConfig.to_dict()``); ``sim.testbed.<field>`` keys are read from the testbed
    preset ``sim.preset`` with the overrides of ``sim.testbed``.  Keys absent from the
    configuration (an older run) are left out."""
    if not isinstance(config, Mapping):
        raise InvalidInputError(f"config must be a mapping, got {type(config).__name__}")
    out: dict[str, Any] = {}
    testbed = None
    for key in departure.config:
        if key.startswith("sim.testbed."):
            if testbed is None:
                try:
                    from .sim.testbed import get_preset

                    sim = config.get("sim", {})
                    testbed = get_preset(sim.get("preset", "lwr4")).replace(**dict(sim.get("testbed") or {})).to_dict()
                except Exception:  # an unknown preset or override in an old run: show nothing rather than guess
                    testbed = {}
            field_name = key.split(".", 2)[2]
            if field_name in testbed:
                out[key] = testbed[field_name]
            continue
        try:
            out[key] = _lookup(config, key)
        except KeyError:
            continue
    return out
