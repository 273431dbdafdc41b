# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The shared ``main()`` of the node executables: the executor choice, spinning, shutting down.

Each case runs :func:`omni_mm.nodes.runner.run_nodes` in a child process (rclpy's signal
handling is per process) with a hard time-out, so a spin that never returns fails the test
instead of hanging it.
"""

import select
import signal
import subprocess
import sys
import time

from omni_mm.nodes import runner
from omni_mm.params import ConfigError
import pytest

pytestmark = pytest.mark.ros

#: a lone node with a wall-clock timer and nothing to receive: the case the events executor's
#: unbounded ``spin()`` got wrong (its timer never ran, and Ctrl-C did not end it)
CHILD = """
import sys
import rclpy
from omni_mm.nodes.runner import run_nodes

def factory():
    node = rclpy.create_node('runner_check')
    ticks = []

    def tick():
        ticks.append(1)
        print('tick', len(ticks), flush=True)
        if len(ticks) == 3 and sys.argv[1] == 'stop':
            rclpy.shutdown()

    node.create_timer(0.05, tick)
    return [node]

sys.exit(run_nodes(factory, args=[]))
"""


def _child(ros_env, executor, how):
    env = dict(ros_env, OMNI_MM_EXECUTOR=executor)
    return subprocess.Popen([sys.executable, '-c', CHILD, how], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _finish(proc, timeout_s=20.0):
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f'run_nodes did not return within {timeout_s} s; output {out!r} {err!r}')
    return proc.returncode, out, err


@pytest.mark.parametrize('executor', runner.EXECUTORS)
def test_a_lone_timer_runs_and_a_shutdown_ends_the_spin(executor, ros_env):
    code, out, err = _finish(_child(ros_env, executor, 'stop'))
    assert code == 0, err
    assert 'tick 3' in out


@pytest.mark.parametrize('executor', runner.EXECUTORS)
def test_ctrl_c_ends_the_spin_with_exit_code_0(executor, ros_env):
    proc = _child(ros_env, executor, 'run')
    try:
        deadline = time.monotonic() + 20.0
        seen = ''
        while 'tick 2' not in seen:                 # spinning, its timer running
            left = deadline - time.monotonic()
            # a bounded wait: a child whose timer never runs prints nothing
            if left <= 0.0 or not select.select([proc.stdout], [], [], left)[0]:
                break
            line = proc.stdout.readline()
            if not line:
                break
            seen += line
        assert 'tick 2' in seen, f'the timer did not run: {seen!r}'
        proc.send_signal(signal.SIGINT)
        code, _, err = _finish(proc)
        assert code == 0, err
    finally:
        if proc.poll() is None:     # never leave a spinning child behind
            proc.kill()
            proc.communicate()


def test_an_unknown_executor_is_one_error_line_and_exit_code_2(ros_env):
    code, out, err = _finish(_child(ros_env, 'multi', 'stop'))
    assert code == 2
    assert err.strip() == ("error: OMNI_MM_EXECUTOR='multi': expected one of events, single")
    assert 'tick' not in out


def test_the_choice_reads_the_environment(monkeypatch):
    monkeypatch.delenv(runner.EXECUTOR_ENV, raising=False)
    assert runner.executor_choice() == 'events'
    monkeypatch.setenv(runner.EXECUTOR_ENV, ' Single ')
    assert runner.executor_choice() == 'single'
    monkeypatch.setenv(runner.EXECUTOR_ENV, 'threads')
    with pytest.raises(ConfigError, match='OMNI_MM_EXECUTOR'):
        runner.executor_choice()


def test_spin_for_runs_every_ready_callback_of_its_slice(ros_context, monkeypatch):
    from std_msgs.msg import String
    node = __import__('rclpy').create_node('spin_for_check', context=ros_context)
    got = []
    node.create_subscription(String, 'spin_for_check', lambda m: got.append(m.data), 100)
    pub = node.create_publisher(String, 'spin_for_check', 100)
    for choice in runner.EXECUTORS:
        monkeypatch.setenv(runner.EXECUTOR_ENV, choice)
        executor = runner.make_executor(context=ros_context)
        executor.add_node(node)
        got.clear()
        runner.spin_for(executor, 0.3)                  # discovery of the own subscription
        for i in range(20):
            pub.publish(String(data=str(i)))
        runner.spin_for(executor, 0.5)
        executor.remove_node(node)
        executor.shutdown()
        assert got == [str(i) for i in range(20)], (choice, got)
    node.destroy_node()


#: a subscription flooded faster than its callback keeps up (from a thread of the same process:
#: the queue never empties); the child prints the longest of 20 slices of 0.05 s
FLOOD = """
import sys, threading, time
import rclpy
from std_msgs.msg import String
from omni_mm.nodes.runner import make_executor, spin_for

rclpy.init()
node = rclpy.create_node('flood_check')
pub = node.create_publisher(String, 'flood_check', 100)

def slow(msg):
    t = time.perf_counter()
    while time.perf_counter() - t < 0.002:    # 2 ms: 500 messages/s at most
        pass

node.create_subscription(String, 'flood_check', slow, 100)
stop = []

def flood():
    while not stop:
        for _ in range(10):
            pub.publish(String(data='x'))
        time.sleep(0.01)                      # about 1000 messages/s

threading.Thread(target=flood, daemon=True).start()
executor = make_executor()
executor.add_node(node)
time.sleep(0.3)
longest = 0.0
for _ in range(20):
    t0 = time.monotonic()
    spin_for(executor, 0.05)
    longest = max(longest, time.monotonic() - t0)
stop.append(1)
print(f'longest {longest:.3f}', flush=True)
"""


@pytest.mark.parametrize('executor', runner.EXECUTORS)
def test_spin_for_returns_while_callbacks_keep_coming(ros_env, executor):
    # the mission checks its verdict (success, time limit) between slices: with the events
    # executor a slice spun by spin_until_future_complete never returned while a
    # subscription's queue stayed full (this child hung to its time-out), and under load the
    # verdict came hundreds of simulated seconds late. A slice now ends after the callbacks
    # of at most one ready event (here a queue of 100, 0.2 s)
    env = dict(ros_env, OMNI_MM_EXECUTOR=executor)
    proc = subprocess.Popen([sys.executable, '-c', FLOOD], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    code, out, err = _finish(proc, timeout_s=60.0)
    assert code == 0, err
    longest = float(out.split()[-1])
    assert longest < 5.0, out
