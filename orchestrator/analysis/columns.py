"""The columns of every table an analysis writes, so that an empty table is still a CSV with
its header (a spreadsheet or pandas reads it as zero rows of those columns)."""

from __future__ import annotations

SUMMARY = ["count", "n_trials", "n_participants", "per_trial", "mean_duration_s",
           "sd_duration_s", "mean_force_n", "contact_s", "contact_samples", "weight"]
FILE_REASON = ["file", "reason"]
PAIR_TEST = ["a", "b", "n"]

COLUMNS: dict[str, list[str]] = {
    "sessions": ["participant", "protocol", "status", "trials", "q0", "session"],
    "skipped_sessions": ["participant", "session", "reason"],
    "read": ["experiment", "files", "rows", "flagged", "skipped"],
    "skipped_files": FILE_REASON,
    "dropped_rows": [*FILE_REASON, "rows"],
    "flagged_rows": [*FILE_REASON, "rows"],
    "flags": ["experiment", "flag", "files", "first_file"],
    "handshakes_by_trial": ["file", "participant", "controller", "trial", *SUMMARY],
    "handshakes_by_controller": ["controller", *SUMMARY],
    "handshakes_by_participant": ["participant", *SUMMARY],
    "handshakes": ["participant", "controller", "trial", "handshake", "duration_s",
                   "mean_force_n"],
    "delay_test": ["participant", "file", *SUMMARY],
    "force_comparison": ["a", "b", "test", "unit", "why", "effect", "n_a", "n_b", "mean_a",
                         "sd_a", "mean_b", "sd_b", "t", "df", "p", "effect_size",
                         "handshake_mean_a", "handshake_sd_a", "handshake_mean_b",
                         "handshake_sd_b", "note", "table_mean_a", "table_mean_b"],
    "force_map_points": ["F_h_n", "q_ref_minus_q0", "residual"],
    "questionnaire_participant_means": ["phase", "question", "controller", "participant",
                                        "mean"],
    "questionnaire_descriptive": ["phase", "question", "controller", "n", "M", "SD",
                                  "ci95_half_width"],
    "questionnaire_tests": ["phase", "question", *PAIR_TEST, "m_pairs", "t", "df", "p",
                            "p_bonferroni", "note", "stars"],
    "questionnaire_friedman": ["phase", "question", "k", "n", "chi2", "df", "p", "note"],
    "questionnaire_wilcoxon": ["phase", "question", *PAIR_TEST, "W", "p", "p_holm", "note"],
    "preferred_delay": ["participant", "delay_s", "source", "session"],
    # study analyze
    "study_participants": ["participant", "session", "trials", "q0", "order"],
    "study_excluded": ["participant", "status", "reason"],
    "questions_table_6_1": ["phase", "id", "text", "low (1)", "high", "scale"],
    "order_effect": ["outcome", "n_trials", "n_participants", "model", "position_chi2",
                     "position_df", "position_p", "previous_chi2", "previous_df",
                     "previous_p", "controller_chi2", "controller_df", "controller_p",
                     "position_slope", "position_slope_se", "note"],
    "order_trials": ["participant", "trial", "position", "controller", "previous"],
}
#: tables named after a phase kind or a participant
PREFIXED: dict[str, list[str]] = {
    "std_vs_tw_": ["step", "level", "tw_s", "std_n"],
    "step_means_": ["participant", "step", "level", "q0", "mean_force_n", "n_trials"],
    "step_average_": ["step", "level", "mean_force_n", "sd_force_n", "n_participants"],
    "participant_": ["controller", "trials", "positions", "mean_force_n", "handshakes"],
}


def columns(name: str, rows: list[dict]) -> list[str]:
    """The header of table ``name``: its rows' keys in order, or, for an empty table, the
    columns it has when it has rows (none for a plug-in's table this module does not know)."""
    if rows:
        return list(dict.fromkeys(k for r in rows for k in r))
    if name in COLUMNS:
        return COLUMNS[name]
    return next((cols for prefix, cols in PREFIXED.items() if name.startswith(prefix)), [])
