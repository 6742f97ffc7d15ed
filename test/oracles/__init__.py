"""Readable restatements of the model (docs/model.md) in plain numpy: the tests' oracles.

Product code holds one implementation of every equation, as compiled kernels; these are
written the way the document states them (matrices, elementwise numpy), from the physical
parameters rather than the kernels' constant groups, so that a test comparing the two
compares two independent writings. Nothing in the product imports them.
"""
