"""Controller types the framework can host: each one's scenario section, law builder, record,
fleet evaluation, metrics, summary and figures, in one registry entry."""
