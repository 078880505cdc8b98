"""The robot layer: arm models, the Drake systems, diagram builders and replays (imports Drake)."""
