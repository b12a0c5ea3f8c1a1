"""What a command from the CLI starts before its own modules are imported (about 0.2 s of
numpy, YAML and the configuration): the plot process, whose import of matplotlib is the
longest wait of a replay, and on a first command the kernel's compile in a second process
(docs/performance.md, "How mca replay uses the two cores").

The CLI calls `begin` first thing in a command; the command takes the plot process with
`take()` (None when none was started: the Python API starts its own); `end()`, called by
the CLI when the command has ended, closes one that was not taken (a refused option or
configuration)."""

from __future__ import annotations

from mca_cli.commands.common import KERNEL_ALGORITHMS

_plotter = None


def begin(plots: bool, algorithm: str) -> None:
    """Start the plot process (if plots), then the kernel's compile if `algorithm` runs the
    kernel and numba's cache lacks it; the plot process then yields the cores to the compile."""
    global _plotter
    if plots and _plotter is None:
        from mca_cli.render.plot_process import PlotProcess

        _plotter = PlotProcess()
    if algorithm in KERNEL_ALGORITHMS:
        from mca_cli.core.engine import start_compiling

        if start_compiling() and _plotter is not None:
            _plotter.yield_to_compile()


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
