"""The committed fixture the web player's BodyDefTable port is checked against
(mp4fba/web/test/body_tables.test.js) is what the compositor's key_weights gives today."""

from __future__ import annotations

from tests.web_key_weights import FIXTURE, text


def test_the_committed_key_weights_are_the_compositors():
    assert FIXTURE.read_text() == text(), "run: python -m tests.web_key_weights"
