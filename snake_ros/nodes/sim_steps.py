"""
Stepping a paused ``snake_simulator``: StepSimulation and SimulateSteps (simulation_interfaces).

One step is one publish period, run by the node's pacer (Pacer.step) and published as
in free run. The service callback is a coroutine: it runs up to MOTION_BLOCK_PERIODS
periods, then lets the executor serve other callbacks before the next block. The action
steps one period per turn of the executor, so feedback, cancel requests and other
callbacks get through between steps.
"""

import time

from snake_ros.nodes.pacing import MOTION_BLOCK_PERIODS
from snake_ros.nodes.pacing import WAIT_POLL_S


def result_msg(msg, code, message=''):
    """simulation_interfaces/msg/Result ``code`` with ``message`` (``msg``: the msg module)."""
    return msg.Result(result=code, error_message=message)


class _Yield:
    """
    Awaitable that lets the executor serve other callbacks once, then resumes.

    rclpy runs a coroutine callback as a task and resumes a pending task at the start of
    its next turn. While the task is pending, its callback group (the node's mutually
    exclusive default group) is busy, so the node's own timers and guard conditions are
    left out of the executor's wait set; ``Executor.wake()`` (the executor's own guard
    condition, always waited on) makes the next turn come at once.
    """

    def __init__(self, node):
        self._node = node

    def __await__(self):
        executor = self._node.executor
        if executor is not None:
            executor.wake()
        yield


class SimSteps:
    """The step_simulation service and simulate_steps action callbacks on a node's pacer."""

    def __init__(self, node, msg, action, on_stepped):
        self._node = node
        self._pacer = node.pacer
        self._msg = msg
        self._action = action
        self._on_stepped = on_stepped       # called after each block that ran

    def not_steppable_reason(self):
        """Why no step can run now (one line), or None."""
        if not self._pacer.paused:
            return 'the simulation is PLAYING: pause it first (steps run only when paused)'
        if not self._node.context.ok():
            return 'the node is shutting down'
        return None

    def _try_step_block(self, wanted: int):
        """Run up to ``wanted`` periods (Pacer.step): how many, or None while it waits."""
        done = self._pacer.step(wanted)
        if done is not None:
            self._on_stepped()
        return done

    async def _run_steps(self, steps: int, block: int):
        """
        Run ``steps`` periods, ``block`` at most between two turns of the executor.

        Returns (steps done, None), or (steps done, the one-line reason it stopped early).
        """
        done = 0
        while done < steps:
            reason = self.not_steppable_reason()
            if reason:
                return done, reason
            ran = self._try_step_block(min(steps - done, block))
            if ran is None:                   # waiting for a trajectory
                time.sleep(WAIT_POLL_S)
                await _Yield(self._node)
                continue
            done += ran
            if done < steps:
                await _Yield(self._node)
        return done, None

    async def on_step(self, request, response):
        """StepSimulation: up to MOTION_BLOCK_PERIODS periods between two executor turns."""
        codes = self._msg.Result
        steps = int(request.steps)
        with self._pacer.lock:
            reason = self.not_steppable_reason()
            if reason is not None:
                response.result = result_msg(
                    self._msg, codes.RESULT_OPERATION_FAILED, f'step_simulation refused: {reason}')
                return response
        done, reason = await self._run_steps(steps, MOTION_BLOCK_PERIODS)
        if reason is not None:
            response.result = result_msg(
                self._msg, codes.RESULT_OPERATION_FAILED,
                f'step_simulation stopped after {done} of {steps} steps: {reason}')
        else:
            response.result = result_msg(self._msg, self._msg.Result.RESULT_OK)
        return response

    async def execute_steps(self, goal_handle):
        """SimulateSteps: one period per turn of the executor, feedback after each."""
        codes = self._msg.Result
        action = self._action.SimulateSteps
        result = action.Result()
        steps = int(goal_handle.request.steps)
        feedback = action.Feedback(completed_steps=0, remaining_steps=steps)
        done = 0
        while done < steps:
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                result.result = result_msg(
                    self._msg, codes.RESULT_OK, f'canceled after {done} of {steps} steps')
                return result
            _, reason = await self._run_steps(1, 1)
            if reason is not None:
                goal_handle.abort()
                result.result = result_msg(
                    self._msg, codes.RESULT_OPERATION_FAILED,
                    f'simulate_steps stopped after {done} of {steps} steps: {reason}')
                return result
            done += 1
            feedback.completed_steps = done
            feedback.remaining_steps = steps - done
            goal_handle.publish_feedback(feedback)
            await _Yield(self._node)
        goal_handle.succeed()
        result.result = result_msg(self._msg, self._msg.Result.RESULT_OK)
        return result
