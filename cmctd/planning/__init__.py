"""Planning in a real env: the planner base, the Online Composer and Replan, the planner registry, the one episode loop, the evaluation harness, parallel resumable dataset parts."""
