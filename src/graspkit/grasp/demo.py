"""The grasp step of ``graspkit demo``: simulate tabletop scenes, predict grasps with the shipped
model, lift the best one into the robot frame, and score it against the geometric ground truth: the
rectangle metric, and whether the grasp passes the checks the labels come from (``grasps_hold``)."""

from __future__ import annotations

import numpy as np

N_SCENES = 3


def run_demo(section, ctx) -> str:
    from graspkit.geometry import image_to_robot_grasps, top_grasp_correct
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.sample import GraspSample
    from graspkit.grasp.visualise import prediction_figure
    from graspkit.sim.tabletop import grasps_hold, render_scene

    predictor = GraspPredictor.load(None, device=ctx.device)
    seed = int(ctx.rng("grasp").integers(0, 2**31 - 1))
    rows, correct, holding = [], 0, 0
    for i in range(N_SCENES):
        scene = render_scene(i, seed)
        sample = GraspSample(rgb=scene.rgb, depth=scene.stereo_depth, grasps=scene.grasps, object_id=scene.object_id,
                             name=f"scene {i}: {scene.object_id}", mask=scene.mask)
        pred = predictor.predict(sample.rgb, sample.depth)
        ok = top_grasp_correct(pred.grasps, sample.grasps)
        correct += ok
        best = pred.grasps[:1]
        holds = bool(len(best)) and bool(grasps_hold(scene, best)[0])
        holding += holds
        depth = np.where(scene.perfect_depth > 0, scene.perfect_depth, 0.0)
        position, opening = "no depth at the centre", float("nan")
        if len(best) and depth[int(round(best.y[0])), int(round(best.x[0]))] > 0:
            # the simulator's world frame is the robot frame here (table at z = 0)
            robot = image_to_robot_grasps(best, depth, scene.camera, scene.T_world_camera)
            position = ", ".join(f"{v:.3f}" for v in robot.position[0])
            opening = float(robot.opening[0])
        section.image(f"scene-{i}", prediction_figure(sample, pred, ok),
                      "Simulated RGB with true grasps (green) and the predicted best grasp (red); "
                      "quality, angle and width maps of the network.")
        rows.append([scene.object_id, len(sample.grasps), bool(ok), holds, float(best.quality[0]) if len(best) else 0.0,
                     position, opening, round(pred.ms_total, 1)])
    section.text(f"Model: {predictor.config.architecture.hparams}; trained on simulated scenes only.")
    section.text("'holds' asks the scene's geometry whether the top grasp closes on the object: contacts "
                 "inside the friction cone and between the jaws, jaws and palm clear. The rectangle metric only "
                 "compares it with a sample of the true grasps.")
    section.table(["object", "true grasps", "top grasp correct", "holds (geometry)", "quality", "robot position (m)",
                   "opening (m)", "ms"], rows)
    return (f"{correct}/{N_SCENES} simulated scenes: top grasp correct (rectangle metric); "
            f"{holding}/{N_SCENES} hold (geometry)")
