"""docs/errors.md lists exactly the error messages the code can raise, each with cause and fix."""

from __future__ import annotations

from errormessages import ERRORS, documented_messages, raised_messages


def test_every_message_the_code_raises_is_documented_with_a_cause_and_a_fix():
    raised, documented = raised_messages(), documented_messages()
    missing = sorted(set(raised) - set(documented))
    assert not missing, "add to docs/errors.md:\n" + "\n".join(
        f"{t!r} ({', '.join(sorted(w for _, w in raised[t]))})" for t in missing)
    for template, (error, cause, fix) in documented.items():
        assert cause and fix, f"docs/errors.md: {template!r} needs a cause and a fix"


def test_docs_list_no_message_the_code_no_longer_raises():
    stale = sorted(set(documented_messages()) - set(raised_messages()))
    assert not stale, f"remove from docs/errors.md: {stale}"


def test_the_error_class_and_exit_code_columns_match_the_code():
    raised, documented = raised_messages(), documented_messages()
    for template, sites in raised.items():
        classes = sorted({c for c, _ in sites})
        assert documented[template][0] == f"{'/'.join(classes)} ({ERRORS[classes[0]]})", template
    assert len(raised) > 100
