"""The shipped server config and the `gcs up` flags."""

from __future__ import annotations

import pytest

from gcs.app.settings import ServerSettings, load_server_settings
from gcs.cli import build_parser
from gcs.commands.up import overrides_from
from gcs.config_files import ConfigError

pytestmark = pytest.mark.unit


def test_default_config_is_the_embedded_demo() -> None:
    settings = load_server_settings()
    assert settings == ServerSettings()  # the file and the model defaults agree
    assert settings.world == "forest" and settings.planner == "pipeline" and settings.controller == "rpt"
    assert [(g.count, g.kind) for g in settings.swarm] == [(3, "physical"), (3, "virtual")]
    assert settings.host == "127.0.0.1"
    assert (settings.rates.physics_hz, settings.rates.control_hz, settings.rates.planning_hz) == (500, 50, 10)
    assert settings.rates.ui_hz >= 20


def test_flags_override_the_file() -> None:
    args = build_parser().parse_args(["up", "--world", "empty", "--physical", "2", "--virtual", "5", "--no-ui"])
    settings = load_server_settings(args.config, **overrides_from(args))
    assert settings.world == "empty" and not settings.ui
    assert [(g.count, g.kind) for g in settings.swarm] == [(2, "physical"), (5, "virtual")]


def test_bad_values_name_the_field(tmp_path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("rates: {physics_hz: 500, control_hz: 33}\n")
    with pytest.raises(ConfigError, match="rates"):
        load_server_settings(path)
    path.write_text("swarm: [{count: 0}]\n")
    with pytest.raises(ConfigError, match=r"swarm\.0\.count"):
        load_server_settings(path)
