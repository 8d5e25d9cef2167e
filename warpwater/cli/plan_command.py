"""``warpwater plan SCENE``: print the plan of :func:`warpwater.plan_scene.plan_scene` (its parser is
:func:`warpwater.cli.parsers.add_plan_parser`)."""


def cmd_plan(args) -> int:
    """Run ``warpwater plan``: print the plan; exit status 1 when it misses the budget or the
    error bound (the plan is still printed), 0 when it meets both."""
    import json
    import sys

    from ..plan import TABLE_KINDS, check_table_file
    from ..plan_from_scene import plan_scene

    if args.table is not None and args.table not in TABLE_KINDS:
        check_table_file(args.table, "--table")
    result = plan_scene(args.scene, budget_ms=args.budget_ms, error=args.error, device=args.device,
                        table=args.table)
    if getattr(args, "json", False):
        d = result.to_dict()
        print(json.dumps(d, indent=1, default=float))
    else:
        print(result.explain())
    missed = []
    if not result.meets_budget:
        missed.append(f"the budget of {result.needs.budget_ms:g} ms is not met ({result.total_ms:.2f} ms per frame)")
    if not result.meets_error:
        missed.append(f"the error bound {result.error_bound:.1e} is not met "
                      f"({max(result.error, result.body_error):.2e})")
    if missed:
        print(f"warpwater plan: {'; '.join(missed)}", file=sys.stderr)
        return 1
    return 0
