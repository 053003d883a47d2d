"""A Likert item, and the thesis's five (ch. 6): what is asked and what 1 and the top of the
scale mean."""

from __future__ import annotations

from dataclasses import dataclass

THESIS_QUESTIONS: list[dict[str, str]] = [
    {"id": "Q1", "text": "Quality of the handshake", "low": "very poor", "high": "very good"},
    {"id": "Q2", "text": "Human-likeness of the handshake", "low": "very robot-like",
     "high": "very human-like"},
    {"id": "Q3", "text": "Responsiveness of the robot", "low": "not responsive at all",
     "high": "very responsive"},
    {"id": "Q4", "text": "Who was the leader", "low": "I was the leader",
     "high": "the robot was the leader"},
    {"id": "Q5", "text": "Personality of the robot", "low": "shy, hesitant, introvert",
     "high": "confident, secure, extrovert"},
]


@dataclass(frozen=True, slots=True)
class Question:
    """One Likert item: ``low``/``high`` label the ends of the 1..scale range."""

    id: str
    text: str
    low: str
    high: str
