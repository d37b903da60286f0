"""Model factories: textbook components (:mod:`phsym.models.components`) and, later, the paper's robots.

Every factory is a pure function returning a fresh :class:`phsym.PHSystem`.
"""
