"""Tests of analysis.figures: every figure is written as a PNG of the requested pixel size,
with the expected panels, labelled axes with units, a legend and a title."""

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from analysis import figures as fg
from analysis.ensemble import bound_ratio_table, mark_outliers, rve_table

FIGSIZE = (5.0, 3.5)  # inches: small, to keep rendering fast
DPI = 150


def _table(confs=(1e6, 5e6), ns=(1000, 10000), realizations=6, seed=0):
    """Small moduli table: KUBC = SUBC x ratio, ratio falling with n (1 + 3/sqrt(n))."""
    rng = np.random.default_rng(seed)
    rows = []
    for conf in confs:
        for n in ns:
            for kind in ("secant", "tangent"):
                for r in range(realizations):
                    base = 2e8 * (conf / 1e6) ** 0.5 * np.exp(rng.normal(0, 0.1, 3))
                    for b in ("KUBC", "SUBC"):
                        f = 1 + 3 / np.sqrt(n) if b == "KUBC" else 1.0
                        rows.append(dict(n=n, realization=r, confinement_Pa=conf, boundary=b, kind=kind,
                                         E=base[0] * f, G=base[1] * f, K=base[2] * f,
                                         window=0.6e-3 * n ** (1 / 3), porosity=0.38))
    return pd.DataFrame(rows)


def _summary(rng):
    rows = []
    for b in ("walls", "periodic"):
        for conf in (1e6, 5e6):
            for n in (1000, 10000, 100000):
                for r in range(3):
                    rows.append(dict(boundary=b, n_grains=n, sigma_c_Pa=conf, realization=r,
                                     porosity=0.40 - 0.01 * np.log10(n) + rng.normal(0, 0.004),
                                     coordination_number=4.5 + rng.normal(0, 0.1),
                                     window_size_m=0.6e-3 * n ** (1 / 3) * (1 + rng.normal(0, 0.01))))
    return pd.DataFrame(rows)


def _check_png(path, figsize=FIGSIZE, dpi=DPI):
    img = imread(path)
    # savefig without a tight box gives exactly figsize x dpi pixels (rounded).
    assert img.shape[:2] == (round(figsize[1] * dpi), round(figsize[0] * dpi))
    assert img[..., :3].std() > 0.01  # something was drawn on the white canvas


def _check_axes(fig, count, log_x=None):
    assert len(fig.axes) == count
    assert fig.get_suptitle()
    for ax in fig.axes:
        # Units in parentheses on both axes, a panel title and a legend.
        assert "(" in ax.get_xlabel() and ax.get_xlabel().endswith(")")
        assert "(" in ax.get_ylabel() and ax.get_ylabel().endswith(")")
        assert ax.get_title()
        assert ax.get_legend() is not None
        if log_x is not None:
            assert ax.get_xscale() == ("log" if log_x else "linear")


@pytest.fixture(scope="module")
def table():
    return mark_outliers(_table())[0]


def test_window_and_porosity_figure(tmp_path):
    s = _summary(np.random.default_rng(1))
    fig = fg.plot_window_and_porosity(s)
    _check_axes(fig, 2, log_x=True)  # n spans two decades
    # One curve per confinement x boundary in each panel.
    assert len(fig.axes[1].get_legend().get_texts()) == 4
    p = fg.window_and_porosity_figure(s, tmp_path / "window_porosity.png", figsize=FIGSIZE)
    _check_png(p)


def test_moduli_histograms(tmp_path, table):
    fig = fg.plot_moduli_histogram(table, 1000, 1e6)
    _check_axes(fig, 2 * 3)  # kinds x moduli
    # Rendering is what costs time: write one modulus and one kind only.
    one = table[(table.confinement_Pa == 1e6) & (table.kind == "secant")]
    paths = fg.moduli_histograms(one, tmp_path / "hist", moduli=("E",), figsize=FIGSIZE)
    assert [p.name for p in paths] == ["moduli_histogram_n1000_1MPa.png", "moduli_histogram_n10000_1MPa.png"]
    for p in paths:
        _check_png(p)


def test_weibull_fit_figure(tmp_path, table):
    fig = fg.plot_weibull_fit(table, kind="tangent")
    _check_axes(fig, 3 * 2 * 2)  # moduli x (confinements x boundaries)
    p = fg.weibull_fit_figure(table[table.confinement_Pa == 5e6], tmp_path / "weibull.png", moduli=("K",),
                              figsize=FIGSIZE)
    _check_png(p)
    with pytest.raises(ValueError, match="kind"):
        fg.plot_weibull_fit(table, kind="chord")


def test_bound_ratio_figure(tmp_path, table):
    ratios = bound_ratio_table(table, n_boot=200)
    fig = fg.plot_bound_ratios(ratios, delta=0.05)
    _check_axes(fig, 2 * 3, log_x=True)  # kinds x moduli
    titles = [ax.get_title() for ax in fig.axes]
    assert all("Voigt/Reuss" in t for t in titles[:3]) and all("Sachs/Taylor" in t for t in titles[3:])
    # The dashed 1 + delta line is drawn in every panel at the requested height.
    for ax in fig.axes:
        assert any(np.allclose(line.get_ydata(), 1.05) and line.get_linestyle() == "--" for line in ax.get_lines())
    p = fg.bound_ratio_figure(ratios[(ratios.modulus == "G") & (ratios.kind == "tangent")],
                              tmp_path / "ratios.png", delta=0.05, figsize=FIGSIZE)
    _check_png(p)


def test_rve_figure_from_csv(tmp_path, table):
    rv = rve_table(table, delta=0.05, n_boot=200)
    csv = tmp_path / "rve.csv"
    rv.to_csv(csv, index=False)
    fig = fg.plot_rve(csv)
    _check_axes(fig, 2, log_x=False)  # 1 and 5 MPa: less than a decade
    p = fg.rve_figure(csv, tmp_path / "rve.png", figsize=FIGSIZE)
    _check_png(p)


def test_effective_moduli_figure(tmp_path, table):
    fig = fg.plot_effective_moduli(table)
    _check_axes(fig, 3)
    # Two boundaries x two kinds in each panel.
    assert len(fig.axes[0].get_legend().get_texts()) == 4
    p = fg.effective_moduli_figure(table, tmp_path / "effective.png", n=1000, moduli=("E",), figsize=FIGSIZE,
                                   dpi=100)
    _check_png(p, dpi=100)
    with pytest.raises(ValueError, match="n = 7"):
        fg.plot_effective_moduli(table, n=7)


def test_save_figure_rejects_bad_path(tmp_path, table):
    fig = fg.plot_effective_moduli(table)
    with pytest.raises(ValueError, match=".png"):
        fg.save_figure(fig, tmp_path / "effective.pdf")
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- plotted data


def _errorbar_series(ax):
    """{label: (x, y, half-heights of the error bars)} of every errorbar drawn on `ax`."""
    out = {}
    for c in ax.containers:
        line, _, bars = c.lines
        x, y = (np.asarray(v, float) for v in line.get_data())
        seg = np.asarray(bars[0].get_segments()) if bars else np.full((len(x), 2, 2), np.nan)
        out[c.get_label()] = (x, y, 0.5 * (seg[:, 1, 1] - seg[:, 0, 1]))
    return out


def test_effective_moduli_series_are_the_ensemble_means(table):
    """Each plotted point is the mean (bar: sample s.d.) of the kept rows of its boundary, kind
    and confinement at the chosen n, in MPa, recomputed here from the table rows.  n = 1000
    holds the rows the outlier filter removed (so the filter shows in the means), the default
    n is the largest."""
    assert not table.loc[table.n == 1000, "kept"].all()
    for n, fig in ((1000, fg.plot_effective_moduli(table, n=1000)), (table["n"].max(), fg.plot_effective_moduli(table))):
        _check_effective_means(table, n, fig)


def _check_effective_means(table, n, fig):
    for ax, m in zip(fig.axes, ("E", "G", "K")):
        series = _errorbar_series(ax)
        assert len(series) == 4
        for b in ("KUBC", "SUBC"):
            for k in ("secant", "tangent"):
                (label,) = [lb for lb in series if lb.startswith(f"{b} {k}")]
                x, y, e = series[label]
                confs = np.sort(table["confinement_Pa"].unique())
                np.testing.assert_allclose(x, confs / 1e6, rtol=1e-15)
                for i, c in enumerate(confs):
                    v = table.loc[(table.boundary == b) & (table.kind == k) & (table.confinement_Pa == c)
                                  & (table.n == n) & table.kept, m].to_numpy()
                    assert v.size >= 3
                    # float round-off of a mean of a handful of values, then / 1e6
                    assert y[i] == pytest.approx(v.mean() / 1e6, rel=1e-12)
                    assert e[i] == pytest.approx(v.std(ddof=1) / 1e6, rel=1e-9)


def test_bound_ratio_series_are_the_table_ratios(table):
    """Each curve is the ratio column of its (kind, modulus, confinement) rows, against n (x
    spread by one display factor per curve), with the bootstrap interval as its bar; and the
    synthetic table was built with KUBC = SUBC (1 + 3/sqrt(n)) realization by realization, so
    where the outlier filter kept the same realizations the ratio is that factor."""
    ratios = bound_ratio_table(table, n_boot=200)
    fig = fg.plot_bound_ratios(ratios, delta=0.05)
    kinds, moduli = ("secant", "tangent"), ("E", "G", "K")
    checked = 0
    for i, k in enumerate(kinds):
        for j, m in enumerate(moduli):
            ax = fig.axes[i * len(moduli) + j]
            lines = {ln.get_label(): ln for ln in ax.get_lines() if ln.get_marker() == "o"}
            for c in (1e6, 5e6):
                g = ratios[(ratios.kind == k) & (ratios.modulus == m) & (ratios.confinement_Pa == c)].sort_values("n")
                x, y = (np.asarray(v, float) for v in lines[f"{c / 1e6:g} MPa"].get_data())
                np.testing.assert_allclose(y, g["ratio"], rtol=1e-15)
                f = x / g["n"].to_numpy(float)
                # one display factor per curve, a few percent at most (10**(+-0.0125) here)
                assert np.ptp(f) < 1e-12 and abs(np.log10(f[0])) <= 0.0125 + 1e-12
                for nn, r in zip(g["n"], g["ratio"]):
                    rows = table[(table.kind == k) & (table.confinement_Pa == c) & (table.n == nn)]
                    ku = set(rows.loc[(rows.boundary == "KUBC") & rows.kept, "realization"])
                    su = set(rows.loc[(rows.boundary == "SUBC") & rows.kept, "realization"])
                    if ku == su:
                        assert r == pytest.approx(1 + 3 / np.sqrt(nn), rel=1e-12)
                        checked += 1
    assert checked > 0


def test_window_and_porosity_series_are_the_ensemble_means():
    """Window size (mm) and porosity points are the means over realizations of each
    (confinement, boundary, n), bars the sample s.d., recomputed here from the summary rows."""
    s = _summary(np.random.default_rng(1))
    fig = fg.plot_window_and_porosity(s)
    ax_w, ax_p = fig.axes
    for ax, col, scale in ((ax_w, "window_size_m", 1e3), (ax_p, "porosity", 1.0)):
        series = _errorbar_series(ax)
        assert len(series) == 4
        for b in ("walls", "periodic"):
            for c in (1e6, 5e6):
                x, y, e = series[f"{c / 1e6:g} MPa, {b}"]
                for i, n in enumerate((1000, 10000, 100000)):
                    v = s.loc[(s.boundary == b) & (s.sigma_c_Pa == c) & (s.n_grains == n), col].to_numpy()
                    assert y[i] == pytest.approx(scale * v.mean(), rel=1e-12)
                    assert e[i] == pytest.approx(scale * v.std(ddof=1), rel=1e-9)
                    assert x[i] / n == pytest.approx(x[0] / 1000, rel=1e-12)   # one display factor
