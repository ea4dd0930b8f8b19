"""``quiet_usd`` keeps what USD prints on stderr out of the report, per use: a batch worker
validates thousands of assets in one process, reusing one scratch file, and no asset's USD
messages may leak into the next one's."""

from __future__ import annotations

import os

from usdsmile.validate.runner import quiet_usd, validate_file


def _say(text: str) -> None:
    os.write(2, text.encode())  # as USD's C++ diagnostics do: to the file descriptor


def test_each_use_captures_only_its_own_messages_nested_ones_too():
    with quiet_usd():
        _say("first asset's warning\n")
    assert quiet_usd.captured == "first asset's warning\n"
    with quiet_usd():
        _say("second\n")
    assert quiet_usd.captured == "second\n"  # the reused file starts empty
    with quiet_usd():
        _say("outer before\n")
        with quiet_usd():
            _say("inner\n")
        assert quiet_usd.captured == "inner\n"
        _say("outer after\n")
    assert quiet_usd.captured == "outer before\nouter after\n"
    with quiet_usd():
        pass
    assert quiet_usd.captured == ""


def test_usds_own_complaint_about_a_broken_layer_stays_out_of_stderr(tmp_path, capfd):
    bad = tmp_path / "broken.usda"
    bad.write_text('#usda 1.0\ndef Xform "Face" (\n    references = @missing_part.usda@\n)\n{\n}\n')
    for _ in range(2):
        with quiet_usd():
            result = validate_file(str(bad))
        assert "missing_part" in quiet_usd.captured or any("missing_part" in f.message for f in result.findings)
    out, err = capfd.readouterr()
    assert "missing_part" not in err
