"""Spangle's names and numbers: its registry name, topics, frames, joints, limits, sensor
layout and colours. The recorder that writes a name and Spangle's abstraction library
(data/abstractions.toml) that reads it cannot drift apart: tests/robot checks the library's
parameters against these."""

from __future__ import annotations

ROBOT_NAME = "spangle"   # its registry name, written in every log's metadata record
