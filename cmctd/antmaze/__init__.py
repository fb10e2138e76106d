"""The AntMaze family: OGBench's ant (8 actuated joints, 29-number observation) in the PointMaze maps,
executed in real MuJoCo. What is here: the worlds and tasks (`world`), a scripted ant expert steered
through the maze by OGBench's BFS rule (`gait`, `expert`), OGBench-protocol navigate and stitch datasets
(`data`), the learned low-level controller's judge (`controller`), episodes whose plans of the ant's
xy the controller tracks with a subgoal every 10 steps (`episode`), the privileged oracle planners
(`oracle`) and the family record (`family`)."""
