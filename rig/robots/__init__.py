"""The robot kinds: each one's definition, and the registry of them."""
