"""Policies, training, evaluation, reports and campaigns built on tmgym."""
