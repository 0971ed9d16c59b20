"""``gimbalctl analyze``: where gimbal lock lies (a two-axis head's keyhole), and which axis
order (a head's mounting) keeps it away."""

from __future__ import annotations

import click

from gimbalctl.cli.session import Session, emit_json, pass_session
from gimbalctl.plain import as_dict


@click.command()
@click.option("--region", metavar="SPEC",
              help="Working region in camera attitude (degrees; positive tilt looks down), "
                   "e.g. 'pan=any, tilt=-30..90, roll=-20..20' (a two-axis head leaves "
                   "the roll out). Default: the config's [analysis] region.")
@click.option("--step", "step_deg", type=click.FloatRange(min=1.0, max=45.0), default=10.0,
              show_default=True, metavar="DEG", help="Sampling step over the region.")
@click.option("--plot", metavar="FILE.png", type=click.Path(dir_okay=False),
              help="Draw the map (needs matplotlib: pip install 'gimbalctl[plot]').")
@click.option("--json", "as_json", is_flag=True, help="Report as JSON.")
@pass_session
def analyze(session: Session, region: str | None, step_deg: float, plot: str | None,
            as_json: bool) -> None:
    """Show where the mechanism's gimbal lock lies and rank the axis orders for a region.

    On a two-axis head: where its keyhole lies (the pan undefined there) and how its four
    possible mountings rank.
    """
    from gimbalctl.analysis.report import analyze as run_analysis
    from gimbalctl.cli.lock_report import report_lines
    from gimbalctl.orientation.region import Region

    config = session.config()
    try:
        parsed = Region.parse(region, config.attitude_names()) if region else None
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--region") from None
    if parsed is None and config.analysis.region:
        # checked when the config was read
        parsed = Region.parse(config.analysis.region, config.attitude_names())
    result = run_analysis(config, parsed, step_deg=step_deg)
    if plot:
        try:
            from gimbalctl.plot.lock_map import plot_map
        except ImportError:
            raise click.UsageError(
                "--plot needs matplotlib: pip install 'gimbalctl[plot]'") from None
        plot_map(result, plot)
    if as_json:
        emit_json(as_dict(result))
    else:
        for line in report_lines(result):
            click.echo(line)
        if plot:
            click.echo(f"map written to {plot}")


COMMANDS = (analyze,)
