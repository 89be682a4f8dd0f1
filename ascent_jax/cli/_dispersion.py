"""`python -m ascent_jax dispersion`: Monte Carlo dispersions around one design.

Writes samples.csv (one row per sample, in sample order), the figures, and summary.json last:
its presence means the run is complete.
"""

import json
import os

from ._common import (
    ALL_CORES_HELP,
    CLIError,
    add_config_option,
    add_design_flags,
    add_quiet_option,
    add_site_options,
    apply_site_options,
    compiling,
    integer,
    load_config_option,
    motors_or_flows,
    nonnegative,
    site_text,
    solver_tolerance,
)

OUTCOME_COLUMNS = ("status", "r_km", "V_kms", "gamma_deg", "a_km", "e", "rp_km", "ra_km",
                   "inserted", "inclination_deg", "max_q_kPa", "max_q_t_s", "max_axial_g",
                   "max_axial_t_s")
FAN_SAMPLES = 200


def _design_from_args(args, catalogue):
    """The nominal Design, a description of where it came from, and its grains (`grains_of`)."""
    import numpy as np

    from ..model import Design

    if args.study is not None and not args.design:
        # Refused, not ignored: --study names a study of a --design file.
        given = "--motors" if args.motors else "--isp/--mdot"
        raise CLIError(f"--study = {args.study!r} applies only with --design FILE, not with "
                       f"{given}; drop --study, or give the design as --design FILE "
                       "--study NAME")
    coasts = [args.coast1, args.coast2]
    d, source, grains = motors_or_flows(args, catalogue, with_grains=True)
    if d is None:
        d, source = _design_from_file(args.design, args.study)
    base = np.asarray(d.coast_s, dtype=float)
    coast = [base[k] if c is None else nonnegative(f"--coast{k + 1}", c)
             for k, c in enumerate(coasts)]
    return Design(d.isp_s, d.mdot_kgs, coast, motors=d.motors), source, grains


def _design_from_file(path, study):
    from ..model import Design

    if study is None:
        raise CLIError("--design needs --study NAME (a study of that result file, e.g. b)")
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as err:
        raise CLIError(f"--design = {path!r} cannot be read: {err.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CLIError(f"--design = {path!r} is not a JSON file: {err}") from None
    except RecursionError:
        raise CLIError(f"--design = {path!r} is nested too deeply to be a result file") \
            from None
    studies = data.get("studies", data) if isinstance(data, dict) else {}
    rec = studies.get(study) if isinstance(studies, dict) else None
    keys = ("isp_s", "mdot_kgs", "coast1_s", "coast2_s")
    if not isinstance(rec, dict) or not all(k in rec for k in keys):
        names = [k for k, v in studies.items() if isinstance(v, dict) and "isp_s" in v] \
            if isinstance(studies, dict) else []
        raise CLIError(f"--study = {study!r} is not a design study of {path}; valid studies: "
                       f"{', '.join(names) or 'none'}")
    try:
        d = Design(rec["isp_s"], rec["mdot_kgs"], [rec["coast1_s"], rec["coast2_s"]])
    except ValueError as err:
        raise CLIError(f"--design = {path!r}, study {study!r}: {err}") from None
    return d, dict(design_file=os.path.abspath(path), study=study)


IGNITION_COLUMNS = ("ignition2_s", "ignition3_s")
"""samples.csv's last columns in a guided run: the realised ignition times of stages 2 and 3."""


def sample_rows(result, ignitions: bool = False):
    """samples.csv rows: the sampled parameters (sample-table names), then the outcomes, and
    where `ignitions` (a guided run) the realised ignition times (IGNITION_COLUMNS)."""
    import numpy as np

    from ..model import status_name

    f, o = result.flight, result.flight.orbit
    names = {int(s): status_name(s) for s in np.unique(f.status)}
    params = [np.asarray(v) for v in result.samples.values()]
    outs = [f.final.r_km, f.final.V_kms, np.rad2deg(f.final.gamma_rad), o.a_km, o.e, o.rp_km,
            o.ra_km]
    tail = [np.rad2deg(np.asarray(o.inclination_rad)), f.loads.max_q_kPa, f.loads.max_q_t_s,
            f.loads.max_axial_g, f.loads.max_axial_t_s]
    if ignitions:
        tail += [f.phase_end_t_s[:, 1], f.phase_end_t_s[:, 3]]
    for i in range(result.n):
        yield ([repr(float(p[i])) for p in params] + [names[int(f.status[i])]]
               + [repr(float(c[i])) for c in outs] + [str(bool(result.inserted[i])).lower()]
               + [repr(float(c[i])) for c in tail])


def _cmd_dispersion(args) -> int:
    import numpy as np

    from ..batch import (
        CONTROL_COLUMNS,
        DEFAULT_DISPERSIONS,
        MAX_SAMPLES,
        SEED_MAX,
        load_dispersions,
        monte_carlo,
        sample_members,
    )
    from ..flight import fly
    from ..io import OutputFolder
    from ..plotting import plot_apsides, plot_apsis_histograms, plot_fan, plot_ground_track

    integer("--n", args.n, 1, MAX_SAMPLES)
    integer("--seed", args.seed, 0, SEED_MAX)
    integer("--chunk-size", args.chunk_size, 1, MAX_SAMPLES)
    solver_tolerance("--rtol", args.rtol)
    if args.max_half_width is not None and not (0 < args.max_half_width <= 0.5):
        raise CLIError(f"--max-half-width = {args.max_half_width:g} is outside the valid range "
                       "(0, 0.5]")
    config = load_config_option(args)
    scenario = apply_site_options(args, config.scenario)
    if config.motors is not None and not (args.motors or args.isp or args.mdot or args.design):
        args.motors = list(config.motors)  # the configuration's [motors]
    design, source, grains = _design_from_args(args, config.catalogue)
    spec = DEFAULT_DISPERSIONS if args.dispersions is None else load_dispersions(args.dispersions)
    with OutputFolder(args.out, result="summary.json") as out:
        with compiling(args, "the Monte Carlo flights"):
            result = monte_carlo(design, spec, n=args.n, seed=args.seed,
                                 vehicle=config.vehicle, scenario=scenario,
                                 target=config.target, rtol=args.rtol, atol=args.rtol,
                                 chunk_size=args.chunk_size,
                                 max_half_width=args.max_half_width, progress=not args.quiet,
                                 grains=grains)
        print(f"batched call (without compile): {result.run_s:.3f} s for {result.n} flights")
        print(f"compile: {result.compile_s:.3f} s")
        low, high = result.interval
        print(f"insertion probability {result.probability:.4f} (95 % Wilson interval "
              f"{low:.4f} .. {high:.4f}), {int(result.inserted.sum())} of {result.n} samples; "
              f"statuses {result.status_counts()}")
        print(config.target.criterion_text())
        print(site_text(scenario))
        k = min(FAN_SAMPLES, result.n)
        # After the samples' progress bar: the figures' flights compile a program of their own.
        with compiling(args, f"the {k} flights of the figures"):
            fan = _fan(fly, sample_members(result, np.arange(k), design, config.vehicle,
                                           scenario, grains=grains))
        with out.open("apsides.png") as fh:
            plot_apsides(result, fh)
        with out.open("apsis_histograms.png") as fh:
            plot_apsis_histograms(result, fh)
        with out.open("fan.png") as fh:
            plot_fan(fan, result.inserted[:k], fh, target=result.target)
        with out.open("ground_tracks.png") as fh:
            plot_ground_track(fan, fh, inserted=result.inserted[:k],
                              site=(float(scenario.latitude_deg), float(scenario.longitude_deg)),
                              title=f"ground tracks of the first {k} samples")
        guided = scenario.guidance is not None
        out.write_csv("samples.csv", [*result.samples, *OUTCOME_COLUMNS,
                                      *(IGNITION_COLUMNS if guided else ())],
                      sample_rows(result, ignitions=guided))
        steered = guided and bool(scenario.guidance.steer)
        if steered:
            out.write_csv("controls.csv", CONTROL_COLUMNS, result.control_rows())
        summary = dict(result.summary(), design=dict(
            isp_s=np.asarray(design.isp_s).tolist(), mdot_kgs=np.asarray(design.mdot_kgs).tolist(),
            coast_s=np.asarray(design.coast_s).tolist(), **source),
            site=dict(latitude_deg=float(scenario.latitude_deg),
                      longitude_deg=float(scenario.longitude_deg),
                      azimuth_deg=float(scenario.azimuth_deg),
                      earth_rotation_rad_s=scenario.earth_rotation_rad_s),
            config=config.record(), rtol=args.rtol, model="docs/model.md")
        if guided:
            summary["guidance"] = scenario.guidance.record()
        path = out.write_json("summary.json", summary)
    print(f"wrote {path}, samples.csv{', controls.csv' if steered else ''} and figures")
    return 0


def _fan(fly, members):
    import jax

    design, vehicle, scenario = members
    flights = jax.jit(jax.vmap(lambda d, v, s: fly(d, v, s, rtol=1e-8, atol=1e-8, n_save=33)))
    return flights(design, vehicle, scenario)


def register(sub) -> None:
    p = sub.add_parser("dispersion", help="Monte Carlo dispersions around one design",
                       description="Fly N dispersed samples of one design from liftoff and "
                                   "judge each by the reach criterion (docs/model.md).",
                       epilog=ALL_CORES_HELP)
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the results")
    p.add_argument("--n", type=int, default=10_000, help="samples (default 10000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--chunk-size", type=int, default=16384, help="samples per batched call")
    p.add_argument("--dispersions", metavar="FILE.toml", default=None,
                   help="dispersion spec (default: the README's default dispersions)")
    add_design_flags(p, files=True)
    p.add_argument("--design", metavar="FILE", help="a result.json of the design experiment")
    p.add_argument("--study", metavar="NAME", help="the study of --design (e.g. b)")
    p.add_argument("--coast1", type=float, default=None,
                   help="coast after stage-1 burnout, s (default: the design's; 0 for --motors "
                        "and --isp/--mdot)")
    p.add_argument("--coast2", type=float, default=None,
                   help="coast after stage-2 burnout, s (default: the design's; 0 for --motors "
                        "and --isp/--mdot)")
    p.add_argument("--max-half-width", type=float, default=None, metavar="P",
                   help="stop early once the 95 %% interval's half-width is at most P")
    p.add_argument("--rtol", type=float, default=1e-8, help="solver tolerance (rtol = atol)")
    add_quiet_option(p, bar=True)
    add_config_option(p, "dispersion uses [vehicle], [scenario] and [steering] (the nominal "
                         "launch, the site, a steering program), [catalogue] (the codes of "
                         "--motors), [motors] (the design when no --motors, --isp/--mdot or "
                         "--design is given), [target] (the reach verdict and its "
                         "tolerances) and [guidance] (ignition triggers and closed-loop "
                         "steering: then ignition2_s, ignition3_s in samples.csv and, when "
                         "it steers, controls.csv).")
    add_site_options(p)
    p.set_defaults(func=_cmd_dispersion)
