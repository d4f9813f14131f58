# PETR (mmdetection3d v1.4.0, projects/PETR) on Waymo's five-camera ring, trained from ringaug's
# pre-cached epochs and validated on ringaug's exported val set.
#
# Learnt from projects/PETR/configs/petr_vovnet_gridmask_p4_800x320.py (called "the original"
# below) and the bases it inherits (configs/_base_/datasets/nus-3d.py, default_runtime.py,
# schedules/cyclic-20e.py); docs/mmdet3d.md (#config, and #epochs for option A) says why each
# setting is what it is. Lines marked "Deviation:" differ from the original, with the reason.
#
# Data (what `ringaug epochs` / `ringaug export --split val` write, docs/formats.md):
#   <data_root>/infos/all_epochs.json  every cached epoch in one file, epoch-major: epoch 0's
#                                      samples (already shuffled) first, then epoch 1's, ...
#   <data_root>/images/...             the five views of every sample, already augmented, at their
#                                      final size; img_path in the infos is relative to data_root
#   <val_root>/infos/val.json          the val set, same layout, not augmented
#
# Run from an mmdetection3d v1.4.0 checkout (projects/PETR must be importable, see custom_imports),
# after editing the variables below (or overriding the keys derived from them, see the next
# paragraph):
#   python tools/train.py /path/to/ringaug/configs/mmdet3d/petr_waymo_ringaug.py
#   python tools/test.py  /path/to/ringaug/configs/mmdet3d/petr_waymo_ringaug.py CKPT
#   RINGAUG_PYTHON=$(which python) ringaug export-preds --infos <val_root>/infos/val.json \
#       --pred <pred_file> --out pred.json
#   ringaug eval --gt <val_root>/gt_nuscenes.json --pred pred.json --rig <val_root>/rig.json
#
# --cfg-options replaces a key after this file has been evaluated: the values derived below from
# the variables at the top are NOT recomputed (img_h / img_w are the only variables nothing else
# is computed from). Override the derived keys together, e.g. for other paths
# `train_dataloader.dataset.data_root=... val_dataloader.dataset.data_root=...
# test_dataloader.dataset.data_root=...`, and for another length `train_cfg.max_iters=N
# train_cfg.val_interval=N param_scheduler.1.T_max=N-500 param_scheduler.1.end=N
# default_hooks.checkpoint.interval=...`. tools/mmdet3d_check.py sets the dataset roots itself.
#
# On a CPU-only machine set model.use_grid_mask=False: PETR's GridMask calls .cuda().

# ---- Variables ----
data_root = 'out/epochs/'  # `ringaug epochs --out` (train)
val_root = 'out/val/'  # `ringaug export --split val --out`
# The size every view was exported at (multiples of 32). Nothing below depends on it: PETR takes
# the shape from the batch; tools/mmdet3d_check.py compares it with the data.
img_h, img_w = 352, 800
num_epochs_cached = 24  # epochs in all_epochs.json (the original trains 24 epochs)
samples_per_epoch = 1000  # samples of one cached epoch
batch_size = 1  # per GPU, as the original (batch > 1 is little used: docs/mmdet3d.md#petr-port-bugs)
num_gpus = 8  # the original's lr (2e-4) is for 8 GPUs x 1 sample
pred_file = 'out/petr/pred_val.pkl'  # where DumpResults writes the val/test predictions

# Option A of docs/mmdet3d.md#epochs: one pass over all cached epochs, in file order, is the
# whole training.
iters_per_epoch = samples_per_epoch // (batch_size * num_gpus)
max_iters = num_epochs_cached * iters_per_epoch
warmup_iters = min(500, max(max_iters // 2, 1))  # 500 as the original; less only for toy runs

# ---- Runtime (the original inherits these from _base_/default_runtime.py) ----
default_scope = 'mmdet3d'
# Deviation: custom_imports as the original, but no _base_: nus-3d.py would bring NuScenesDataset
# kwargs (use_valid_flag) that WaymoDataset rejects, and NuScenesMetric.
custom_imports = dict(imports=['projects.PETR.petr'])
randomness = dict(seed=1, deterministic=False, diff_rank_seed=False)
default_hooks = dict(
    timer=dict(type='IterTimerHook'),
    logger=dict(type='LoggerHook', interval=50),
    param_scheduler=dict(type='ParamSchedulerHook'),
    # Deviation: a checkpoint per cached epoch (by iteration; the original keeps none but the last).
    checkpoint=dict(
        type='CheckpointHook',
        by_epoch=False,
        interval=iters_per_epoch,
        max_keep_ckpts=3,
        save_last=True),
    sampler_seed=dict(type='DistSamplerSeedHook'),
    visualization=dict(type='Det3DVisualizationHook'))
env_cfg = dict(
    cudnn_benchmark=False,
    mp_cfg=dict(mp_start_method='fork', opencv_num_threads=0),
    dist_cfg=dict(backend='nccl'))
# Deviation: iteration-based logging (the training is one iteration-based pass).
log_processor = dict(type='LogProcessor', window_size=50, by_epoch=False)
log_level = 'INFO'
vis_backends = [dict(type='LocalVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')
# Deviation: no pretrained weights by default (the original loads the FCOS3D VoVNet-99 backbone,
# fcos3d_vovnet_imgbackbone-remapped.pth, from a local path); set load_from to use them.
load_from = None
resume = False

# ---- Geometry and classes ----
# As the original: ±51.2 m, which is also the extent of ringaug's freespace maps, so every
# inserted object lies inside it.
point_cloud_range = [-51.2, -51.2, -5.0, 51.2, 51.2, 3.0]
voxel_size = [0.2, 0.2, 8]
# As the original: point_cloud_range with a 10 m margin (position_range[3] is also the largest
# LID depth of the position embedding).
position_range = [-61.2, -61.2, -10.0, 61.2, 61.2, 10.0]
post_center_range = [-61.2, -61.2, -10.0, 61.2, 61.2, 10.0]
# Deviation: Waymo's three classes, in WaymoDataset.METAINFO order, so the labels in the infos
# (Car 0, Pedestrian 1, Cyclist 2) map to themselves; `ringaug export-preds --classes` must
# name the same order.
class_names = ['Car', 'Pedestrian', 'Cyclist']
metainfo = dict(classes=class_names)
input_modality = dict(use_lidar=False, use_camera=True)
# Deviation: 8 box codes (cx, cy, log l, log w, cz, log h, sin, cos), no velocity: Waymo infos
# carry 7-column boxes (docs/mmdet3d.md#info-schema, #petr-inputs); the original's 10 codes fail
# on the L1 loss.
code_size = 8
code_weights = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]

# ---- Model: the original's VoVNet-99 / CPFPN / PETRHead ----
model = dict(
    type='PETR',
    data_preprocessor=dict(
        type='Det3DDataPreprocessor',
        # BGR, 0-255 (cv2 decodes our JPEGs to BGR), Caffe-style as the VoVNet weights expect.
        mean=[103.530, 116.280, 123.675],
        std=[57.375, 57.120, 58.395],
        bgr_to_rgb=False,
        pad_size_divisor=32),
    use_grid_mask=True,
    img_backbone=dict(
        type='VoVNetCP',
        spec_name='V-99-eSE',
        norm_eval=True,
        frozen_stages=-1,
        input_ch=3,
        out_features=('stage4', 'stage5')),
    img_neck=dict(
        type='CPFPN', in_channels=[768, 1024], out_channels=256, num_outs=2),
    pts_bbox_head=dict(
        type='PETRHead',
        num_classes=len(class_names),  # Deviation: 3 classes (10 in the original)
        in_channels=256,
        num_query=900,
        LID=True,
        with_position=True,
        with_multiview=True,
        position_range=position_range,
        normedlinear=False,
        code_size=code_size,  # Deviation: no velocity (see code_size above)
        code_weights=code_weights,  # Deviation: 8 weights (the default has 10, 0.2 for velocity)
        transformer=dict(
            type='PETRTransformer',
            decoder=dict(
                type='PETRTransformerDecoder',
                return_intermediate=True,
                num_layers=6,
                transformerlayers=dict(
                    type='PETRTransformerDecoderLayer',
                    attn_cfgs=[
                        dict(
                            type='MultiheadAttention',
                            embed_dims=256,
                            num_heads=8,
                            attn_drop=0.1,
                            dropout_layer=dict(type='Dropout', drop_prob=0.1)),
                        dict(
                            type='PETRMultiheadAttention',
                            embed_dims=256,
                            num_heads=8,
                            attn_drop=0.1,
                            dropout_layer=dict(type='Dropout', drop_prob=0.1)),
                    ],
                    feedforward_channels=2048,
                    ffn_dropout=0.1,
                    operation_order=('self_attn', 'norm', 'cross_attn', 'norm',
                                     'ffn', 'norm')),
            )),
        bbox_coder=dict(
            type='NMSFreeCoder',
            post_center_range=post_center_range,
            pc_range=point_cloud_range,
            max_num=300,
            voxel_size=voxel_size,
            num_classes=len(class_names)),  # Deviation: 3 classes
        positional_encoding=dict(
            type='SinePositionalEncoding3D', num_feats=128, normalize=True),
        loss_cls=dict(
            type='mmdet.FocalLoss',
            use_sigmoid=True,
            gamma=2.0,
            alpha=0.25,
            loss_weight=2.0),
        loss_bbox=dict(type='mmdet.L1Loss', loss_weight=0.25),
        loss_iou=dict(type='mmdet.GIoULoss', loss_weight=0.0)),
    train_cfg=dict(
        pts=dict(
            grid_size=[512, 512, 1],
            voxel_size=voxel_size,
            point_cloud_range=point_cloud_range,
            out_size_factor=4,
            assigner=dict(
                type='HungarianAssigner3D',
                cls_cost=dict(type='FocalLossCost', weight=2.0),
                reg_cost=dict(type='BBox3DL1Cost', weight=0.25),
                # Fake cost, only to be compatible with the DETR head (as the original).
                iou_cost=dict(type='IoUCost', weight=0.0),
                pc_range=point_cloud_range))))

# ---- Data ----
dataset_type = 'WaymoDataset'  # Deviation: Waymo (NuScenesDataset in the original)
backend_args = None
# Deviation: every prefix empty: img_path in ringaug's infos is relative to data_root (with no
# CAM_* key, WaymoDataset's defaults 'image_0'... would be prepended; docs/mmdet3d.md#loading).
data_prefix = dict(
    pts='',
    CAM_FRONT='',
    CAM_FRONT_LEFT='',
    CAM_FRONT_RIGHT='',
    CAM_SIDE_LEFT='',
    CAM_SIDE_RIGHT='')

# Deviation: no ResizeCropFlipImage / GlobalRotScaleTransImage: ringaug wrote every view already
# augmented at its final size, with cam2img / lidar2cam / bbox_3d already transformed (and the
# port's GlobalRotScaleTransImage is wrong and needs 9-column boxes:
# docs/mmdet3d.md#petr-port-bugs).
train_pipeline = [
    # Deviation: uint8 until the data preprocessor (to_float32=True in the original): 4x less
    # worker IPC; num_views=5 (Waymo's ring; the loader's default, written out).
    dict(
        type='LoadMultiViewImageFromFiles',
        to_float32=False,
        num_views=5,
        backend_args=backend_args),
    dict(
        type='LoadAnnotations3D',
        with_bbox_3d=True,
        with_label_3d=True,
        with_attr_label=False),
    dict(type='ObjectRangeFilter', point_cloud_range=point_cloud_range),
    dict(type='ObjectNameFilter', classes=class_names),
    # Deviation: only the keys a Waymo frame_based info fills (no 2D boxes, centres, depths).
    dict(type='Pack3DDetInputs', keys=['img', 'gt_bboxes_3d', 'gt_labels_3d'])
]
# Pack3DDetInputs' default meta_keys in mmdet3d v1.4.0 (mmdet3d/datasets/transforms/formating.py),
# written out because giving meta_keys replaces them.
default_meta_keys = (
    'img_path', 'ori_shape', 'img_shape', 'lidar2img', 'depth2img', 'cam2img',
    'pad_shape', 'scale_factor', 'flip', 'pcd_horizontal_flip',
    'pcd_vertical_flip', 'box_mode_3d', 'box_type_3d', 'img_norm_cfg',
    'num_pts_feats', 'pcd_trans', 'sample_idx', 'pcd_scale_factor',
    'pcd_rotation', 'pcd_rotation_angle', 'lidar_path',
    'transformation_3d_flow', 'trans_mat', 'affine_aug', 'sweep_img_metas',
    'ori_cam2img', 'cam2global', 'crop_offset', 'img_crop_offset',
    'resize_img_shape', 'lidar2cam', 'ori_lidar2img', 'num_ref_frames',
    'num_views', 'ego2global', 'axis_align_matrix')
test_pipeline = [
    # Deviation: uint8 and no ResizeCropFlipImage, as in training (the val set is exported at the
    # same final size).
    dict(
        type='LoadMultiViewImageFromFiles',
        to_float32=False,
        num_views=5,
        backend_args=backend_args),
    # Deviation: context_name and timestamp in the meta, so DumpResults records the frame key
    # (sample_idx is only the dataset position, docs/mmdet3d.md#loading, #predictions).
    dict(
        type='Pack3DDetInputs',
        keys=['img'],
        meta_keys=default_meta_keys + ('context_name', 'timestamp'))
]

# Dataset settings common to train and val/test (docs/mmdet3d.md#config).
waymo_dataset = dict(
    type=dataset_type,
    data_prefix=data_prefix,
    modality=input_modality,
    metainfo=metainfo,
    box_type_3d='LiDAR',
    load_type='frame_based',
    # Deviation: keep frames without GT (the default True would replace them by random other
    # frames and break the epoch-major order).
    filter_empty_gt=False,
    cam_sync_instances=False,  # ringaug's instances already are what the cameras see
    load_interval=1,
    backend_args=backend_args)

train_dataloader = dict(
    batch_size=batch_size,
    num_workers=4,
    persistent_workers=True,
    # Deviation: file order (option A: the file is already epoch-major and shuffled per epoch).
    sampler=dict(type='DefaultSampler', shuffle=False),
    dataset=dict(
        data_root=data_root,
        ann_file='infos/all_epochs.json',
        pipeline=train_pipeline,
        test_mode=False,
        **waymo_dataset))
val_dataloader = dict(
    batch_size=1,
    num_workers=1,
    persistent_workers=True,
    drop_last=False,
    sampler=dict(type='DefaultSampler', shuffle=False),
    dataset=dict(
        data_root=val_root,
        ann_file='infos/val.json',
        pipeline=test_pipeline,
        test_mode=True,
        **waymo_dataset))
test_dataloader = val_dataloader

# Deviation: no metric in the loop (NuScenesMetric needs nuScenes tokens and lidar2ego): the
# predictions are dumped and scored offline by `ringaug export-preds` + `ringaug eval` (NDS*).
val_evaluator = dict(type='DumpResults', out_file_path=pred_file)
test_evaluator = val_evaluator

# ---- Schedule ----
optim_wrapper = dict(
    type='OptimWrapper',
    optimizer=dict(type='AdamW', lr=2e-4, weight_decay=0.01),
    paramwise_cfg=dict(custom_keys={'img_backbone': dict(lr_mult=0.1)}),
    clip_grad=dict(max_norm=35, norm_type=2))
param_scheduler = [
    dict(
        type='LinearLR',
        start_factor=1.0 / 3,
        begin=0,
        end=warmup_iters,
        by_epoch=False),
    # Deviation: cosine by iteration over what follows the warm-up (by epoch, T_max=24, in the
    # original), since all cached epochs are one iteration-based pass.
    dict(
        type='CosineAnnealingLR',
        T_max=max_iters - warmup_iters,
        begin=warmup_iters,
        end=max_iters,
        by_epoch=False)
]
# Deviation: IterBasedTrainLoop over the epoch-major file (EpochBasedTrainLoop, 24 epochs, in the
# original); validation once, at the end.
train_cfg = dict(
    type='IterBasedTrainLoop', max_iters=max_iters, val_interval=max_iters)
val_cfg = dict(type='ValLoop')
test_cfg = dict(type='TestLoop')
# Deviation: base_batch_size 8 = the batch the lr is for (the original inherits 32 from
# cyclic-20e.py).
auto_scale_lr = dict(enable=False, base_batch_size=batch_size * num_gpus)
find_unused_parameters = False
