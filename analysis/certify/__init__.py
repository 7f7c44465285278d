"""Certified quantities and the conditions of the thesis's theorems (Chapters 3-5, Appendix C)."""
