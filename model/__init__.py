"""The science of the stay-cable service: pure functions on numpy arrays.

No I/O, no database, no web. SI units throughout.
"""
