"""Benchmarks: performance (``python -m drake_flowfield.bench``) and LASA handwriting
(``drake-flowfield bench lasa``); no test asserts a time."""
