"""IEEE C37.118.2 in and out of the TAC graph (nodes c37_server, c37_client; logic in tac.c37)."""


def ros_say(logger):
    """A ``tac.c37.tcp`` ``say`` (level, text) onto an rclpy logger: one call site per severity
    (rclpy refuses one site logging at two)."""

    def say(level: int, text: str) -> None:
        if level >= 40:
            logger.error(text)
        elif level >= 30:
            logger.warning(text)
        elif level >= 20:
            logger.info(text)
        else:
            logger.debug(text)
    return say
