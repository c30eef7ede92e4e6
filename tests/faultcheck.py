"""What every fault test asserts of a refused command (the fault tables of issue 15)."""


def flat(res_or_text) -> str:
    """A CLI result's output (or a text) on one line: Rich wraps long messages."""
    text = res_or_text if isinstance(res_or_text, str) else res_or_text.output
    return " ".join(text.split())


def refused(res, *names, any_of: bool = False) -> None:
    """Exit code 2, no traceback, nothing on stdout, and the message names every one of ``names``
    (with ``any_of``: at least one)."""
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and not res.stdout.strip()
    text = flat(res)
    assert (any if any_of else all)(n in text for n in names), text
