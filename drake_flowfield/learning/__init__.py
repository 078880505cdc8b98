"""The learning layer: flow fields learned from demonstrations (numpy, scipy, scikit-learn; no Drake)."""
