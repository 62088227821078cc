"""The session loop: a session's config, the frame loop that steps and logs it, and the stop flag."""
