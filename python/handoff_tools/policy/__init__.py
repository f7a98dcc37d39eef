"""Policy contracts, the policy registry and the reference observation pipeline."""
