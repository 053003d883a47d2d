"""The population model: seeded, balanced over numbered participants, every parameter from
one file, and a bad file is one clear error."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.simulation import population
from orchestrator.simulation.participant import SimulatedParticipant


def test_the_same_id_and_seed_give_the_same_person_and_others_differ():
    a = population.draw("P01", 3)
    assert population.draw("P01", 3) == a
    assert population.draw("P01", 4) != a
    assert population.draw("P02", 3) != a


def test_hand_sizes_span_the_thesis_q0_range():
    q0s = {population.draw(f"X{i}", 1).q0 for i in range(200)}
    assert min(q0s) == 8500 and max(q0s) == 12000


def test_numbered_participants_are_a_balanced_sample_of_strength():
    pop = population.load()
    spec = pop["grip"]["force_scale"]
    for seed in (1, 2, 3):
        scales = sorted(population.draw(f"P{i:02d}", seed).force_scale for i in range(1, 16))
        # quantiles of the log-normal: each fifteenth of the population holds one participant
        z = np.log(np.array(scales) / spec["median"]) / spec["sigma"]
        from scipy.stats import norm

        u = np.sort(norm.cdf(z))
        assert np.all(np.abs(u - (np.arange(15) + 0.5) / 15) < 0.12)


def _spread_of_study_means(draws: str) -> float:
    """SD over 200 studies of the 15 participants' mean force_scale quantile."""
    from scipy.stats import norm

    pop = population.load()
    spec = pop["grip"]["force_scale"]
    means = []
    for seed in range(200):
        scales = [population.draw(f"P{i:02d}", seed, pop, draws).force_scale
                  for i in range(1, 16)]
        means.append(np.mean(norm.cdf(np.log(np.array(scales) / spec["median"]) / spec["sigma"])))
    return float(np.std(means, ddof=1))


def test_independent_draws_vary_from_study_to_study_as_a_real_sample_stratified_do_not():
    # 15 independent uniform quantiles: their mean has SD 1/sqrt(12 * 15) = 0.075
    assert 0.06 < _spread_of_study_means("independent") < 0.09
    assert _spread_of_study_means("stratified") < 0.03


def test_stratified_draws_are_the_default_and_an_unknown_kind_is_refused():
    assert population.draw("P03", 2) == population.draw("P03", 2, draws="stratified")
    assert population.draw("P03", 2) != population.draw("P03", 2, draws="independent")
    with pytest.raises(population.PopulationError, match="draws 'balanced'"):
        population.draw("P03", 2, draws="balanced")


def test_ids_without_a_number_are_drawn_at_random():
    scales = [population.draw(f"anon-{c}", 1).force_scale for c in "abcdefghijklmnop"]
    assert len(set(scales)) == len(scales)


def test_every_parameter_comes_from_the_population_file(tmp_path):
    text = population.DEFAULT_PATH.read_text().replace("F_int_n: 20.0", "F_int_n: 7.5")
    path = tmp_path / "pop.yaml"
    path.write_text(text)
    assert population.draw("P01", 1, population.load(path)).F_int == 7.5


def test_a_bad_population_file_is_one_clear_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("grip: {}\n")
    with pytest.raises(population.PopulationError, match="missing section 'hand'"):
        population.load(path)
    with pytest.raises(population.PopulationError, match="cannot read"):
        population.load(tmp_path / "none.yaml")


def test_answers_average_the_observed_means_of_the_file():
    pop = population.load()
    means = np.mean([[SimulatedParticipant(population.draw(f"L{i}", 9)).likert("C4")[q]
                      for q in ("Q1", "Q2", "Q3", "Q4", "Q5")] for i in range(400)], axis=0)
    assert means == pytest.approx(pop["likert"]["means"]["C4"], abs=0.12)


def test_the_participant_seed_is_the_one_dry_runs_use():
    from orchestrator.core.seeds import sim_participant_seed

    for pid, seed in (("P01", 0), ("ref01", 7), ("x", 123)):
        assert population.profile_seed(pid, seed) == sim_participant_seed(pid, seed)
