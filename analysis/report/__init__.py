"""Presentation of fleetcert results: figures and, later, reports."""
