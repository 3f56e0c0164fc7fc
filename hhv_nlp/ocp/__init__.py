"""Optimal-control problems posed as NLPs for IPOPT: transcription layer, status handling, problems."""
