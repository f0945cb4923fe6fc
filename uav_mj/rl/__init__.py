"""Gymnasium: the single and vector environments, their spaces, episode seeding and the top-down map."""
