"""The Jazzy `main()` of every node: init, spin, one-line errors, clean shutdown."""

from __future__ import annotations

from collections.abc import Callable, Sequence
import os
import re
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

__all__ = ['init_error', 'spin_node']

def init_error(exc: BaseException, args: Sequence[str] | None = None) -> str:
    """Why ``rclpy.init`` failed (a bad ``--params-file``...) in one line, no C locations."""
    argv = list(sys.argv if args is None else args)
    for flag, value in zip(argv, argv[1:], strict=False):
        if flag == '--params-file' and not os.path.isfile(value):
            return f'--params-file {value}: no such file'
    text = re.sub(r',? at [^\s,]+:\d+', '', str(exc)).strip()
    return text.replace('failed to initialize rcl: ', '') or type(exc).__name__


def spin_node(node_factory: Callable[[], Node], args: list[str] | None = None) -> None:
    """Jazzy `main()`: init, spin until Ctrl-C or external shutdown, then clean up.

    A bad command line or params file (refused by ``rclpy.init``) or parameter (ValueError,
    ParameterException) ends the process with one line and exit status 2, no traceback.
    """
    try:
        rclpy.init(args=args)
    except RuntimeError as exc:  # rclpy's RCLError (not in its public API)
        print(f'error: {init_error(exc, args)}', file=sys.stderr)
        raise SystemExit(2) from None
    node: Node | None = None
    executor: SingleThreadedExecutor | None = None
    try:
        # an executor of our own, not rclpy's global one: a Ctrl-C at the very start of the
        # spin reset the global executor to None under rclpy.spin (its shutdown callback),
        # which then failed with an AttributeError (exit status 1) instead of ending cleanly
        executor = SingleThreadedExecutor()
        node = node_factory()
        rclpy.spin(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f'error: {type(exc).__name__}: {exc}', file=sys.stderr)
        raise SystemExit(2) from None
    except RuntimeError:
        # rclpy's RCLError (a RuntimeError; not in its public API) after the context went
        # away on Ctrl-C is the normal end; anything while the context is alive is real
        if rclpy.ok():
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
