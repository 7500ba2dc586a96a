"""The IPOPT options a problem file may pass through (`solver.ipopt`): numerical ones only.

A problem file travels (shared by users, run by CI from pull requests), so it must never
make IPOPT load a library or open a file: `hsllib`, `pardisolib`, `output_file`,
`option_file_name`, the HSL and Pardiso linear solvers (loaded from a library at run
time) and the print options are not on this list. Each allowed option has its kind
checked here, before any solver is built; IPOPT still checks the ranges of the values
(`nlp_policy.check_ipopt_options`, on a one-variable problem).
"""

from __future__ import annotations

import math

# Real-valued options: tolerances, barrier, line search, initialisation, scaling.
NUMBERS = frozenset("""
    tol dual_inf_tol constr_viol_tol compl_inf_tol
    acceptable_tol acceptable_dual_inf_tol acceptable_constr_viol_tol
    acceptable_compl_inf_tol acceptable_obj_change_tol
    max_cpu_time max_wall_time diverging_iterates_tol bound_relax_factor
    obj_scaling_factor nlp_scaling_max_gradient nlp_scaling_min_value
    nlp_lower_bound_inf nlp_upper_bound_inf
    mu_init mu_max mu_min mu_target mu_max_fact mu_linear_decrease_factor
    mu_superlinear_decrease_power barrier_tol_factor tau_min
    bound_push bound_frac slack_bound_push slack_bound_frac constr_mult_init_max
    bound_mult_init_val warm_start_bound_push warm_start_bound_frac
    warm_start_slack_bound_push warm_start_slack_bound_frac warm_start_mult_bound_push
    warm_start_mult_init_max
    alpha_red_factor alpha_min_frac kappa_d s_max theta_max_fact theta_min_fact eta_phi
    obj_max_inc tiny_step_tol tiny_step_y_tol
    required_infeasibility_reduction recalc_y_feas_tol
    mumps_pivtol mumps_pivtolmax
""".split())

# Integer-valued options: iteration limits and counters.
INTEGERS = frozenset("""
    max_iter acceptable_iter max_soc max_resto_iter watchdog_shortened_iter_trigger
    watchdog_trial_iter_max limited_memory_max_history mumps_mem_percent
    mumps_permuting_scaling mumps_pivot_order mumps_scaling
""".split())

# Options with a fixed set of settings; only settings that load nothing from outside.
CHOICES: dict[str, frozenset[str]] = {
    "linear_solver": frozenset({"mumps", "spral"}),  # the ones CasADi's IPOPT ships
    "mu_strategy": frozenset({"monotone", "adaptive"}),
    "mu_oracle": frozenset({"probing", "loqo", "quality-function"}),
    "fixed_mu_oracle": frozenset({"probing", "loqo", "quality-function", "average_compl"}),
    "adaptive_mu_globalization": frozenset({"kkt-error", "obj-constr-filter",
                                            "never-monotone-mode"}),
    "line_search_method": frozenset({"filter", "cg-penalty", "penalty"}),
    "alpha_for_y": frozenset({"primal", "bound-mult", "min", "max", "full", "min-dual-infeas",
                              "safer-min-dual-infeas", "primal-and-full", "dual-and-full",
                              "acceptor"}),
    "nlp_scaling_method": frozenset({"none", "user-scaling", "gradient-based"}),
    "hessian_approximation": frozenset({"exact", "limited-memory"}),
    "limited_memory_update_type": frozenset({"bfgs", "sr1"}),
    "fixed_variable_treatment": frozenset({"make_parameter", "make_parameter_nodual",
                                           "make_constraint", "relax_bounds"}),
    "bound_mult_init_method": frozenset({"constant", "mu-based"}),
    "warm_start_init_point": frozenset({"yes", "no"}),
    "honor_original_bounds": frozenset({"yes", "no"}),
    "accept_every_trial_step": frozenset({"yes", "no"}),
    "expect_infeasible_problem": frozenset({"yes", "no"}),
    "start_with_resto": frozenset({"yes", "no"}),
    "mehrotra_algorithm": frozenset({"yes", "no"}),
    "recalc_y": frozenset({"yes", "no"}),
    "check_derivatives_for_naninf": frozenset({"yes", "no"}),
    "skip_finalize_solution_call": frozenset({"yes", "no"}),
}

ALLOWED = NUMBERS | INTEGERS | frozenset(CHOICES)


def check_option(name: str, value) -> str | None:
    """Why `name: value` is refused as a pass-through IPOPT option, or None."""
    if name not in ALLOWED:
        return (f"'{name}' is not among the numerical IPOPT options cdoc passes through "
                "(tolerances, iteration limits, barrier, line search, scaling, linear solver "
                "mumps or spral; nothing that names a file or a library); see "
                "docs/problem-format.md")
    if name in CHOICES:
        if not isinstance(value, str) or value not in CHOICES[name]:
            return f"expected one of {', '.join(sorted(CHOICES[name]))}, got {value!r}"
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"expected a number, got {type(value).__name__}"
    if name in INTEGERS and not isinstance(value, int):
        return f"expected a whole number, got {value!r}"
    if not math.isfinite(value):
        return "expected a finite number"
    return None
