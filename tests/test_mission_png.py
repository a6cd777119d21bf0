"""mission.png: every kind of mark on it is in its legend."""

from disomp_mav.kinematic import simulate
from disomp_mav.outputs import plot_run
from disomp_mav.scenario import load_scenario


def test_the_legend_names_the_uavs_and_every_symbol(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    seen = []
    real = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: (seen.append(fig), real(fig, *a, **k)))
    r = simulate(load_scenario("paper-case4"), "disomp+", 150, 0)
    assert r.summary["targets_destroyed"] >= 1
    plot_run(r, tmp_path / "mission.png")
    (fig,) = seen
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["UAV1", "UAV2", "UAV start", "target start", "target end", "target track", "destroyed", "threat"]
    assert (tmp_path / "mission.png").read_bytes()[:4] == b"\x89PNG"
