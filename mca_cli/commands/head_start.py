"""What a command from the CLI starts before its own modules are imported (about 0.2 s of
numpy, YAML and the configuration): the plot process, whose import of matplotlib is the
longest wait of a replay (docs/performance.md, "How mca replay uses the two cores"). The
kernel's compile on a first command is started by the command itself, once its options and
configuration are accepted (engine.start_compiling); the plot process then yields the cores
to it.

The CLI calls `begin` first thing in a command; the command takes the plot process with
`take()` (None when none was started: the Python API starts its own); `end()`, called by
the CLI when the command has ended, closes one that was not taken (a refused option or
configuration)."""

from __future__ import annotations

_plotter = None


def begin(plots: bool) -> None:
    """Start the plot process (if plots)."""
    global _plotter
    if plots and _plotter is None:
        from mca_cli.render.plot_process import PlotProcess

        _plotter = PlotProcess()


def take():
    """The plot process `begin` started, now the caller's to close (None if none)."""
    global _plotter
    plotter, _plotter = _plotter, None
    return plotter


def end() -> None:
    """Close a plot process that no command took."""
    plotter = take()
    if plotter is not None:
        plotter.close()
