"""Keys, certificates and access control of secure distributed runs."""
