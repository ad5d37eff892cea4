"""`gcs vehicle report` writes one non-trivial HTML file with bench constants, effects and held-out gap plots."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.cli import main
from gcs.flightlog import write_flight_log
from gcs.identification.bench_data import write_bench_csv
from gcs.identification.manoeuvres import circle, position_steps
from gcs.identification.synthetic_bench import NUSWARM_MOTOR, synthetic_bench
from gcs.identification.workflow import fly_manoeuvres
from gcs.vehicle import EffectsConfig, load_vehicle
from gcs.virtual_world.geofence import AxisAlignedBox

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_report_smoke(tmp_path):
    fence = AxisAlignedBox(np.array([-3.0, -3.0, 0.0]), np.array([3.0, 3.0, 3.0]))
    hover = np.array([0.0, 0.0, 1.2])
    nominal = load_vehicle("nuswarm")
    physical = nominal.with_effects(
        EffectsConfig.model_validate({"rotor_drag": {"dx": 0.35, "dy": 0.35}, "thrust_scale": {"k": 0.9}})
    ).model_copy(update={"name": "hidden"})
    manoeuvres = [position_steps(hover, fence, axis=0, hold_s=0.5), circle(hover, fence, speed_m_s=1.5, laps=1),
                  position_steps(hover, fence, axis=1, hold_s=0.5)]
    flights = fly_manoeuvres([physical], manoeuvres, fence, controller_vehicle=nominal, rng=np.random.default_rng(3))[0]
    paths = [write_flight_log(tmp_path / f.logs[0].source, f.logs[0]) for f in flights]
    bench = write_bench_csv(tmp_path / "bench.csv", synthetic_bench(NUSWARM_MOTOR, np.random.default_rng(1)))
    out = tmp_path / "report.html"
    code = main(["vehicle", "report", "--bench", str(bench), "--vehicle", "nuswarm", "--flights", *map(str, paths[:2]),
                 "--holdout", str(paths[2]), "--out", str(out)])
    assert code == 0
    text = out.read_text()
    assert text.count("data:image/png;base64,") >= 2
    assert "k_t =" in text and "thrust_scale" in text and "twin / nominal" in text
    assert len(text) > 50_000
