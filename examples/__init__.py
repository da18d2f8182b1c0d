"""Example systems (.ssd) and the paper's scenarios and report."""
