"""Config validation: each kind of bad config gives its one-line error."""

from __future__ import annotations

import math
import re
import textwrap
from pathlib import Path

import pytest

from pamid.config import load_identify_config, load_synth_config
from pamid.config.search import DEFAULT_SEARCH
from pamid.errors import ConfigError

GOOD = """
experiments:
  - {name: short, log: sample.csv, configuration: short}
"""


def write(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_defaults_and_relative_paths(tmp_path):
    cfg = load_identify_config(write(tmp_path, GOOD))
    assert cfg.experiments[0].log == (tmp_path / "sample.csv").resolve()
    assert cfg.output_dir == (tmp_path / "runs/identify").resolve()
    # no ga: section: the default search (islands); the operators keep the paper's settings
    assert cfg.ga.islands is not None and cfg.ga.islands.count == DEFAULT_SEARCH["islands"]["count"]
    assert cfg.ga.population == DEFAULT_SEARCH["population"] and cfg.ga.polish.enabled
    assert (cfg.ga.pm, cfg.ga.pc, cfg.ga.elite) == (0.4, 0.6, 1)
    # a ga: section starts from the paper's GA (500 x 1000, one population, no polish)
    cfg = load_identify_config(write(tmp_path, GOOD + "ga: {pm: 0.4}\n"))
    assert cfg.ga.population == 500 and cfg.ga.generations == 1000
    assert cfg.ga.islands is None and not cfg.ga.polish.enabled


def test_overrides_apply_on_top_of_the_default_search(tmp_path):
    cfg = load_identify_config(write(tmp_path, GOOD), {"ga": {"population": 12}})
    assert cfg.ga.population == 12 and cfg.ga.islands is not None
    assert cfg.ga.generations == DEFAULT_SEARCH["generations"]
    from pamid.config import IdentifyConfig

    built = IdentifyConfig.model_validate({"experiments": [{"log": "a.csv", "configuration": "short"}]})
    assert built.ga == load_identify_config(write(tmp_path, GOOD)).ga  # in Python as from a file
    from pamid.pipeline.problem import _as_config

    over = {"ga": {"population": 12}}
    assert _as_config(built, over).ga == load_identify_config(write(tmp_path, GOOD), over).ga
    assert _as_config(built, over).ga.islands is not None
    assert cfg.fitness_resolved().units == {"theta1": "deg", "p_left": "kPa", "p_right": "kPa"}
    assert cfg.experiments[0].theta2_rad == 0.0
    m = cfg.constants.model()
    assert (m.p_atm, m.p_supply, m.pulley_radius) == (101_300.0, 707_000.0, 0.1)
    assert m.valve_area == pytest.approx(1e-5)


def test_configuration_values(tmp_path):
    cfg = load_identify_config(
        write(
            tmp_path,
            """
        experiments:
          - {log: a.csv, configuration: long}
          - {log: b.csv, configuration: 90}
        """,
        )
    )
    assert cfg.experiments[0].theta2_rad == pytest.approx(math.pi)
    assert cfg.experiments[1].theta2_rad == pytest.approx(math.pi / 2)


def test_overrides_merge(tmp_path):
    cfg = load_identify_config(write(tmp_path, GOOD), {"seed": 5, "ga": {"population": 7, "generations": None}})
    assert cfg.seed == 5 and cfg.ga.population == 7 and cfg.ga.generations == DEFAULT_SEARCH["generations"]


@pytest.mark.parametrize(
    "text, message",
    [
        (
            GOOD + "ga:\n  populaton: 3\n",
            r"c.yaml: ga.populaton: unknown key 'populaton' \(did you mean 'population'\?",
        ),
        (GOOD + "colour: red\n", r"c.yaml: colour: unknown key 'colour'"),
        (GOOD + "ga:\n  population: 0\n", r"ga.population: Input should be greater than or equal to 2 \(got 0\)"),
        (GOOD + "seed: -1\n", r"seed: Input should be greater than or equal to 0 \(got -1\)"),
        (GOOD + "ga:\n  generations: -3\n", r"ga.generations: Input should be greater than or equal to 1 \(got -3\)"),
        (GOOD + "ga:\n  population: many\n", r"ga.population: Input should be a valid integer.*\(got 'many'\)"),
        (GOOD + "ga:\n  pm: 1.5\n", r"ga.pm: Input should be less than or equal to 1 \(got 1.5\)"),
        (GOOD + "ga:\n  population: 5\n  elite: 5\n", r"elite \(5\) must be smaller than population \(5\)"),
        (
            GOOD + "parameters:\n  J_S: {lower: 30, upper: 10}\n",
            r"parameters.J_S: lower bound 30.0 is above upper bound 10.0 \(did you swap",
        ),
        (
            GOOD + "parameters:\n  Gain: {fixed: 2.0}\n",
            r"parameters.Gain.fixed: value 2.0 lies outside its bounds \[0.8, 1.2\]",
        ),
        (GOOD + "parameters:\n  J_s: {lower: 1}\n", r"unknown parameter 'J_s'; did you mean 'J_S'\?"),
        (GOOD + "parameters:\n  B: {lowr: 1}\n", r"parameters.B.lowr: unknown key 'lowr' \(did you mean 'lower'\?"),
        ("seed: 1\n", r"c.yaml: experiments: required key is missing"),
        ("experiments: []\n", r"experiments: List should have at least 1 item"),
        (
            "experiments:\n  - {log: a.csv, configuration: medium}\n",
            r"experiments\[0\].configuration: configuration must be 'short' \(theta2 = 0\), "
            r"'long' \(theta2 = 180 deg\) or a theta2 angle",
        ),
        (
            "experiments:\n  - {log: a.csv, window: [5, 1]}\n",
            r"experiments\[0\].window: window start must be before its end",
        ),
        ("experiments:\n  - {log: a.csv}\n  - {log: a.csv}\n", r"experiment names must be unique, 'a' appears twice"),
        (
            GOOD + "simulator:\n  backend: cuda\n",
            r"simulator.backend: Input should be 'numba' or 'numpy' \(got 'cuda'\)",
        ),
        (GOOD + "simulator:\n  step_ms: 0\n", r"simulator.step_ms: Input should be greater than 0"),
        (
            GOOD + "simulator:\n  step_ms: 0.002\n",
            r"simulator.step_ms: step_ms is in milliseconds: 0.002 ms .*did you give seconds",
        ),
        (
            GOOD + "fitness:\n  units: {theta1: furlong}\n",
            r"fitness.units: .*unit 'furlong' for theta1; expected one of deg, rad",
        ),
        (GOOD + "fitness:\n  weights: {theta1: -1}\n", r"weight of theta1 must be a finite number >= 0"),
        (GOOD + "constants:\n  p_supply_kPa: 50\n", r"p_supply_kPa \(50.0\) must exceed p_atm_kPa"),
        (
            GOOD + "format:\n  signals:\n    theta1: {column: a, unit: parsec}\n",
            r"format.signals.theta1.unit: .*parsec",
        ),
        ("experiments: [\n", r"c.yaml:2:1: invalid YAML"),
        ("", r"c.yaml: the config is empty"),
        ("- 1\n- 2\n", r"the config must be a mapping of keys, got list"),
    ],
)
def test_bad_configs_give_one_line(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message) as info:
        load_identify_config(write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope.yaml: config file not found \(check the path\)"):
        load_identify_config(tmp_path / "nope.yaml")


def test_yaml_is_loaded_safely(tmp_path):
    p = write(tmp_path, "experiments: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_identify_config(p)


def test_synth_config(tmp_path):
    cfg = load_synth_config(write(tmp_path, "logs:\n  - {name: s, path: s.csv}\nparameters: {Cf: 0.1}\n"))
    assert cfg.parameters == {"Cf": 0.1} and cfg.sensors.encoder_counts_per_rev == 8000
    with pytest.raises(ConfigError, match=r"unknown parameter 'cf'"):
        load_synth_config(write(tmp_path, "logs:\n  - {name: s, path: s.csv}\nparameters: {cf: 0.1}\n"))


def test_unquoted_off_and_on_are_read_as_words(tmp_path):
    # YAML 1.1 reads a bare off/on as a boolean; the word settings take it back as the word
    text = GOOD + "simulator: {step_check: off}\nuncertainty: {profiles: on}\n"
    cfg = load_identify_config(write(tmp_path, text))
    assert cfg.simulator.step_check == "off"
    assert cfg.uncertainty.profiles == "on"
    cfg = load_identify_config(write(tmp_path, GOOD + "uncertainty: {profiles: off}\n"))
    assert cfg.uncertainty.profiles == "off"
    with pytest.raises(ConfigError, match="step_check"):  # 'on' is not one of its words
        load_identify_config(write(tmp_path, GOOD + "simulator: {step_check: on}\n"))


def test_the_step_defaults_to_the_models(tmp_path):
    from pamid.config import DEFAULT_STEP_MS
    from pamid.models import registry
    from pamid.models.arm import ARM_STEP_MS

    cfg = load_identify_config(write(tmp_path, GOOD))
    assert cfg.simulator.step_ms == ARM_STEP_MS == 2.5  # the arm's: Table 4 holds plants unstable at 5 ms
    assert load_identify_config(write(tmp_path, GOOD + "simulator: {step_ms: 5}\n")).simulator.step_ms == 5.0
    assert load_identify_config(write(tmp_path, GOOD), {"simulator": {"step_ms": 4}}).simulator.step_ms == 4.0
    assert registry.builtin()["pam-joint"].default_step_ms is None  # the others: DEFAULT_STEP_MS
    assert DEFAULT_STEP_MS == 5.0


def test_polish_sigma0_is_checked_and_enters_the_fingerprint(tmp_path):
    from pamid.ga.checkpoint import fingerprint_settings

    cma = GOOD + "ga: {polish: {enabled: true, method: CMA-ES, sigma0: [0.1, 0.01]}}\n"
    assert load_identify_config(write(tmp_path, cma)).ga.polish.cma_sigma0() == [0.1, 0.01]
    off = GOOD + "ga: {polish: {enabled: false, method: CMA-ES, sigma0: 0.05}}\n"
    assert load_identify_config(write(tmp_path, off)).ga.polish.cma_sigma0() is None  # no polish runs
    for bad, said in [
        ("{method: Powell, sigma0: 0.1}", "polish.sigma0 is CMA-ES's step size; method Powell has none"),
        ("{method: CMA-ES, sigma0: 1.5}", "must be a step size in (0, 1]"),
        ("{method: CMA-ES, sigma0: []}", "non-empty list"),
        ("{method: CMA-ES, sigma0: true}", "got true (a yes/no value)"),
        ("{method: CMA-ES, sigma0: [0.1, true]}", "(a yes/no value)"),
    ]:
        with pytest.raises(ConfigError, match=re.escape(said)):
            load_identify_config(write(tmp_path, GOOD + f"ga: {{polish: {bad}}}\n"))
    plain = load_identify_config(write(tmp_path, GOOD + "ga: {polish: {enabled: true, method: CMA-ES}}\n"))
    assert fingerprint_settings(plain)["ga.polish.sigma0"] is None
    default = load_identify_config(write(tmp_path, GOOD))
    assert fingerprint_settings(default)["ga.polish.sigma0"] == DEFAULT_SEARCH["polish"]["sigma0"]


def test_overrides_of_the_default_search_drop_the_keys_they_make_meaningless(tmp_path):
    from pamid.config import IdentifyConfig
    from pamid.pipeline.problem import _as_config

    built = IdentifyConfig.model_validate({"experiments": [{"log": "a.csv", "configuration": "short"}]})
    loaded = load_identify_config(write(tmp_path, GOOD), {"ga": {"population": 12}})
    for over in ({"ga": {"method": "cma-es"}}, {"ga": {"polish": {"method": "Powell"}}}):
        again = _as_config(loaded, over)  # a loaded default search, overridden again
        assert again.ga.population == 12
        for cfg in (load_identify_config(write(tmp_path, GOOD), over), _as_config(built, over), again):
            if over["ga"].get("method") == "cma-es":
                assert cfg.ga.method == "cma-es" and cfg.ga.islands is None
                assert cfg.ga.polish.sigma0 == DEFAULT_SEARCH["polish"]["sigma0"]
            else:
                assert cfg.ga.polish.method == "Powell" and cfg.ga.polish.sigma0 is None
                assert cfg.ga.islands is not None and cfg.ga.polish.maxiter == DEFAULT_SEARCH["polish"]["maxiter"]
    # what the user wrote is still checked
    with pytest.raises(ConfigError, match="not islands: remove ga.islands"):
        load_identify_config(write(tmp_path, GOOD), {"ga": {"method": "cma-es", "islands": {"count": 2}}})
    assert "islands" in DEFAULT_SEARCH and "sigma0" in DEFAULT_SEARCH["polish"]  # the default is not changed


def test_ga_windows_are_checked_and_enter_the_fingerprint(tmp_path):
    from pamid.config.control import load_control_config
    from pamid.ga.checkpoint import fingerprint_settings

    cfg = load_identify_config(write(tmp_path, GOOD + "ga: {windows: {length_s: 2}}\n"))
    assert (cfg.ga.windows.length_s, cfg.ga.windows.slope_s) == (2.0, 0.05)
    assert not cfg.uses_default_search
    for bad, said in [
        ("{length_s: 0}", "greater than 0"),
        ("{length_s: 1, slope_s: -1}", "greater than 0"),
        ("{length: 1}", "length"),
    ]:
        with pytest.raises(ConfigError, match=re.escape(said)):
            load_identify_config(write(tmp_path, GOOD + f"ga: {{windows: {bad}}}\n"))
    plain = load_identify_config(write(tmp_path, GOOD + "ga: {population: 10}\n"))
    assert plain.ga.windows is None and fingerprint_settings(plain)["ga.windows"] is None
    default = load_identify_config(write(tmp_path, GOOD))
    assert default.uses_default_search and default.ga.windows is not None
    assert fingerprint_settings(default)["ga.windows.length_s"] == DEFAULT_SEARCH["windows"]["length_s"]
    off = load_identify_config(write(tmp_path, GOOD), {"ga": {"windows": False}})  # null would mean "not given"
    assert off.uses_default_search and off.ga.windows is None and off.ga.islands is not None
    assert fingerprint_settings(off)["ga.windows"] is None
    on = load_identify_config(write(tmp_path, GOOD + "ga: {windows: true}\n"))
    assert (on.ga.windows.length_s, on.ga.windows.slope_s) == (1.0, 0.05)
    assert load_identify_config(write(tmp_path, GOOD + "ga: {windows: false}\n")).ga.windows is None
    tune = Path(__file__).parents[2] / "configs" / "tune-quick.yaml"
    with pytest.raises(ConfigError, match="not cut into windows"):
        load_control_config(tune, {"ga": {"windows": {"length_s": 1.0}}})


def test_screen_generations_is_checked_and_enters_the_fingerprint(tmp_path):
    from pamid.ga.checkpoint import fingerprint_settings

    one = "ga: {population: 20, generations: 10, polish: {enabled: false}, islands: null, screen_generations: %s}\n"
    cfg = load_identify_config(write(tmp_path, GOOD + one % 4))
    assert cfg.ga.options().screen_generations == 4
    assert fingerprint_settings(cfg)["ga.screen_generations"] == 4
    assert fingerprint_settings(load_identify_config(write(tmp_path, GOOD + one % 0)))["ga.screen_generations"] == 0
    with pytest.raises(ConfigError, match="screen_generations"):
        load_identify_config(write(tmp_path, GOOD + one % -1))
    with pytest.raises(ConfigError, match="screens the GA of one population"):
        load_identify_config(write(tmp_path, GOOD + "ga: {screen_generations: 3, islands: {count: 2}}\n"))
