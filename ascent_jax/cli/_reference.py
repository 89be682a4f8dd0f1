"""`python -m ascent_jax reference`: solve the minimum-effort 2PBVP and print the solution."""

import json
import math

from ._common import (
    CLIError,
    add_config_option,
    add_quiet_option,
    compiling,
    later,
    load_config_option,
)


def _applies() -> str:
    """What of --config the reference uses (made when the help is shown: it reads the model)."""
    from ..model import INJECTION

    return ("reference uses [scenario] v0_kms (for --v0) and t_final_s (for --tf); the 2PBVP "
            "has no vehicle, atmosphere or catalogue, leaves the launch angle free, and injects "
            f"at the fixed r = {INJECTION.r_km:.2f} km, v = {INJECTION.V_kms:g} km/s, "
            f"gamma = {INJECTION.gamma_rad:g} (docs/model.md, \"Reference trajectory\"), so "
            "[vehicle], [catalogue], [motors], [steering], gamma0_deg, the atmosphere and "
            "[target] do not apply.")


def _target_note(config) -> str | None:
    """A note when the file sets a target the 2PBVP cannot fly to (it is ignored)."""
    from ..model import TARGET
    from ..reference import R_TARGET_KM

    rp, ra = float(config.target.rp_km), float(config.target.ra_km)
    if rp == float(TARGET.rp_km) and ra == float(TARGET.ra_km):
        return None
    return (f"note: [target] rp_km = {rp:g}, ra_km = {ra:g} of {config.path} does not apply to "
            f"reference: the 2PBVP injects at the fixed r = {R_TARGET_KM:g} km (docs/model.md, "
            "\"Reference trajectory\")")


def _cmd_reference(args) -> int:
    import sys

    from ..reference import REFERENCE_KEYS, BVPStatus, solve_reference, solve_reference_for_gamma0

    if args.tf is not None and args.gamma0 is not None:
        raise CLIError("--tf and --gamma0 are exclusive; give one")
    if args.v0 is not None and not (math.isfinite(args.v0) and args.v0 > 0):
        raise CLIError(f"--v0 = {args.v0:g} is outside the valid range (0, inf)")
    if args.tf is not None and not (math.isfinite(args.tf) and args.tf > 0):
        raise CLIError(f"--tf = {args.tf:g} is outside the valid range (0, inf)")
    if args.gamma0 is not None and not (math.isfinite(args.gamma0) and 0 < args.gamma0 < 90):
        raise CLIError(f"--gamma0 = {args.gamma0:g} is outside the valid range (0, 90)")
    config = load_config_option(args)
    v0 = float(config.scenario.v0_kms) if args.v0 is None else args.v0
    tf = float(config.scenario.t_final_s) if args.tf is None else args.tf
    if args.gamma0 is None and not (math.isfinite(tf) and tf > 0):
        raise CLIError(f"tf = {tf:g} ([scenario] t_final_s of {config.path}) is outside the "
                       "valid range (0, inf) for the reference")
    note = _target_note(config)
    if note:
        print(note, file=sys.stderr)
    with compiling(args, "the 2PBVP solve"):
        if args.gamma0 is not None:
            sol = solve_reference_for_gamma0(args.gamma0, v0_kms=v0)
            mode = f"tf for gamma(0) = {args.gamma0:g} deg"
        else:
            sol = solve_reference(tf, v0_kms=v0, continuation_from=400.0 if tf > 400 else None)
            mode = f"given tf = {tf:g} s"
    record = sol.record()
    if args.json:
        print(json.dumps(record))
    else:
        print(f"2PBVP reference ({mode}, V0 = {v0:g} km/s): {record['status']}")
        for key in REFERENCE_KEYS[2:-1]:
            value = record[key]
            print(f"  {key:<16} {'—' if value is None else f'{value:.10g}'}")
        span = record["gamma0_range_deg"]
        if span is not None:
            print(f"  the tf bracket 300–800 s reaches gamma(0) = {span[0]:.4f} .. "
                  f"{span[1]:.4f} deg")
    # Exit status 1: a result without a solution (not bad input, which is 2).
    return 0 if record["status"] == BVPStatus.success.name else 1


def register(sub) -> None:
    p = sub.add_parser("reference", help="solve the minimum-effort 2PBVP reference ascent")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--tf", type=float, default=None,
                       help="final time, s (default: [scenario] t_final_s of --config, else 555)")
    group.add_argument("--gamma0", type=float, default=None,
                       help="find the tf (in 300–800 s) whose optimal launch angle is this, "
                            "deg, in (0, 90) (e.g. 70.1); exit status 1 with status "
                            "gamma0_not_reached and the reachable range if none")
    p.add_argument("--v0", type=float, default=None,
                   help="launch speed, km/s (default: [scenario] v0_kms of --config, else 0.01)")
    add_config_option(p, later(_applies))
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_quiet_option(p)
    p.set_defaults(func=_cmd_reference)
