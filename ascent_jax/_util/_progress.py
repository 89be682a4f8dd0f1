"""Progress bars that end where the work ended."""

__all__ = ["close_at_end"]


def close_at_end(bar, note: str | None = None) -> None:
    """Close a tqdm `bar` at its real end: a loop that stops early (a fit at its tolerance after
    19 of 300 allowed steps, a Monte Carlo run at its interval's width) shows "19/19", not an
    unfinished "19/300"; `note` (e.g. why it stopped) goes after the count."""
    if bar is None:
        return
    if bar.total is None or bar.n < bar.total:
        bar.total = bar.n
    if note:
        bar.set_postfix_str(note, refresh=False)
    bar.refresh()
    bar.close()
