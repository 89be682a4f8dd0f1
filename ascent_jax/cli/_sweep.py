"""`python -m ascent_jax sweep`: the motor × coast grid to one CSV.

Bad input raises CLIError with the field and the value; the physics is `ascent_jax.sweep`.
"""

import math

from ._common import (
    ALL_CORES_HELP,
    CLIError,
    add_config_option,
    add_quiet_option,
    add_site_options,
    apply_site_options,
    compiling,
    load_config_option,
    site_text,
    solver_tolerance,
    stage_code,
)

CSV_COLUMNS = ("stage1", "stage2", "stage3", "coast1_s", "coast2_s", "status", "r_km",
               "V_kms", "gamma_deg", "a_km", "e", "rp_km", "ra_km", "max_alt_km",
               "inclination_deg", "max_q_kPa", "max_axial_g")


def parse_grid(field: str, text: str):
    """'START:STOP:STEP' (inclusive of STOP when on the grid) or a single value, in s: a NumPy
    array."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise CLIError(f"{field} = {text!r} is not START:STOP:STEP or a number") from None
    if len(values) == 1:
        values = [values[0], values[0], 1.0]
    if len(values) != 3:
        raise CLIError(f"{field} = {text!r} is not START:STOP:STEP or a number")
    start, stop, step = values
    if not all(math.isfinite(v) for v in values):
        raise CLIError(f"{field} = {text!r} is not finite")
    if start < 0:
        raise CLIError(f"{field} = {text!r}: START {start:g} is outside the valid range [0, inf)")
    if stop < start:
        raise CLIError(f"{field} = {text!r}: STOP {stop:g} is below START {start:g}")
    if step <= 0:
        raise CLIError(f"{field} = {text!r}: STEP {step:g} is outside the valid range (0, inf)")
    from ..batch import coast_grid

    try:
        return coast_grid(start, stop, step, field=field)
    except ValueError as err:
        raise CLIError(str(err)) from None


def _codes(field: str, codes, stage: int, catalogue):
    if codes is None:
        return None
    given = [c for item in codes for c in item.replace(",", " ").split() if c]
    valid = [m.code for m in catalogue.stage(stage)]
    out = []
    for code in given:
        known = stage_code(field, code, stage, catalogue)
        if known is None:
            raise CLIError(f"{field} = {code!r} is not a stage-{stage} motor; "
                           f"valid codes: {', '.join(valid)}")
        out.append(known)
    if not out:
        raise CLIError(f"{field} = '' names no motor")
    return out


def csv_rows(result):
    """The CSV rows of a SweepResult, in CSV_COLUMNS order (strings; inf/nan as 'inf'/'nan')."""
    import numpy as np

    from ..model import status_name

    f, o = result.final, result.orbit
    cols = [np.asarray(result.coast1_s), np.asarray(result.coast2_s), None,
            np.asarray(f.r_km), np.asarray(f.V_kms), np.rad2deg(np.asarray(f.gamma_rad)),
            np.asarray(o.a_km), np.asarray(o.e), np.asarray(o.rp_km), np.asarray(o.ra_km),
            np.asarray(result.max_alt_km), np.rad2deg(np.asarray(o.inclination_rad)),
            np.asarray(result.loads.max_q_kPa), np.asarray(result.loads.max_axial_g)]
    names = {int(s): status_name(s) for s in np.unique(result.status)}
    for i in range(len(result)):
        yield ([str(result.stage1[i]), str(result.stage2[i]), str(result.stage3[i]),
                f"{cols[0][i]:.6g}", f"{cols[1][i]:.6g}", names[int(result.status[i])]]
               + [repr(float(c[i])) for c in cols[3:]])


def write_csv(result, out, name: str = "sweep.csv") -> str:
    """Write `result` into the held OutputFolder `out`, atomically (see ascent_jax._output)."""
    return out.write_csv(name, CSV_COLUMNS, csv_rows(result))


def verdict_lines(result, target, best: int = 5) -> list[str]:
    """The sweep's verdict: how many flights reach `target` by the reach criterion
    (`ascent_jax.reached`), and the `best` motor combinations by periapsis radius, each at its
    best coasts (flights with status ok)."""
    import numpy as np

    from ..model import Status, reached

    status = np.asarray(result.status)
    rp, ra = np.asarray(result.orbit.rp_km, dtype=float), np.asarray(result.orbit.ra_km,
                                                                      dtype=float)
    hit = reached(status, rp, ra, target)
    n = len(result)
    lines = [f"reach the target (status ok, |ra − {float(target.ra_km):g} km| ≤ "
             f"{float(target.ra_tol_km):g} km, rp ≥ {float(target.rp_min_km):g} km): "
             f"{int(hit.sum())} of {n} "
             "flights"]
    score = np.where((status == int(Status.OK)) & np.isfinite(rp), rp, -np.inf)
    combos = {}
    for i in np.argsort(-score, kind="stable"):
        if not np.isfinite(score[i]) or len(combos) == best:
            break
        key = (str(result.stage1[i]), str(result.stage2[i]), str(result.stage3[i]))
        combos.setdefault(key, int(i))
    if not combos:
        return lines + ["no flight ended with status ok: no periapsis to rank"]
    k = len(combos)
    lines.append(("the best motor combination" if k == 1 else
                  f"the best {k} motor combinations") + " by periapsis radius rp (each at its "
                 "best coasts; status ok):")
    for key, i in combos.items():
        ra_text = f"{ra[i]:.2f} km" if np.isfinite(ra[i]) else "inf (unbound)"
        lines.append(f"  {'+'.join(key):<9} coast1 {float(result.coast1_s[i]):g} s, coast2 "
                     f"{float(result.coast2_s[i]):g} s: rp {rp[i]:.2f} km, ra {ra_text}"
                     + (", reaches the target" if hit[i] else ""))
    return lines


def _cmd_sweep(args) -> int:
    from ..batch import sweep
    from ..io import OutputFolder

    c1 = parse_grid("--coast1", args.coast1)
    c2 = parse_grid("--coast2", args.coast2)
    config = load_config_option(args)
    catalogue = config.catalogue
    s1 = _codes("--stage1", args.stage1, 1, catalogue)
    s2 = _codes("--stage2", args.stage2, 2, catalogue)
    s3 = _codes("--stage3", args.stage3, 3, catalogue)
    if args.chunk_size < 1:
        raise CLIError(f"--chunk-size = {args.chunk_size} is outside the valid range [1, inf)")
    solver_tolerance("--rtol", args.rtol)
    scenario = apply_site_options(args, config.scenario)
    # The folder is checked and held before any work: a second run into it refuses at once.
    with OutputFolder(args.out, result="sweep.csv") as out:
        with compiling(args, "the sweep's flights"):
            result = sweep(c1, c2, s1, s2, s3, vehicle=config.vehicle, scenario=scenario,
                           catalogue=catalogue, rtol=args.rtol, atol=args.rtol,
                           chunk_size=args.chunk_size, progress=not args.quiet)
        path = write_csv(result, out)
    t = result.timing
    print(f"batched call (without compile): {t.run_s:.3f} s for {t.n_flights} flights")
    print(f"compile: {t.compile_s:.3f} s")
    print(site_text(scenario))
    print(f"wrote {path} ({t.n_flights} rows, {t.n_devices} device(s))")
    for line in verdict_lines(result, config.target):
        print(line)
    return 0


def register(subparsers) -> None:
    """Add the `sweep` subcommand."""
    p = subparsers.add_parser("sweep", help="fly the motor x coast grid and write sweep.csv",
                              description="Fly every motor combination against the coast grids, "
                                          "write sweep.csv, and print how many flights reach "
                                          "the target orbit and the best combinations by "
                                          "periapsis.",
                              epilog=ALL_CORES_HELP)
    p.add_argument("--coast1", default="0:300:1", metavar="START:STOP:STEP",
                   help="coast-1 grid, s, inclusive (default 0:300:1)")
    p.add_argument("--coast2", default="0", metavar="START:STOP:STEP",
                   help="coast-2 grid, s (default 0)")
    for n in (1, 2, 3):
        p.add_argument(f"--stage{n}", nargs="+", default=None, metavar="CODE",
                       help=f"stage-{n} motor codes (default: all)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for sweep.csv")
    p.add_argument("--chunk-size", type=int, default=65536, help="flights per batched call")
    p.add_argument("--rtol", type=float, default=1e-8, help="solver tolerance (rtol = atol)")
    add_quiet_option(p, bar=True)
    add_config_option(p, "sweep uses [vehicle], [scenario] and [steering] (the launch, the "
                         "site, a steering program), [catalogue] (the motors of "
                         "--stage1/2/3 and the default 'all'), and [target] for the printed "
                         "verdict only (the CSV holds the orbits, not a verdict); [motors] "
                         "does not apply (the grid names the motors), and [guidance] is "
                         "refused (the sweep flies fixed coasts).")
    add_site_options(p)
    p.set_defaults(func=_cmd_sweep)
